"""The panel's s(theta) plot: the scores the selection recorded, or (for a recording without
them) the scene matched from the markers and the scores recomputed; the plot drawn.

Runs in a background thread (a recomputed selection takes about a second); the caption says
where the scores come from and whether a recomputed theta_t is the recorded one.
"""
from __future__ import annotations

import math
import threading
from typing import Any

from pregrasp_viewer.polar_plot import polar_image
from pregrasp_viewer.scene_match import match_scene
from pregrasp_viewer.selection_scores import SelectionScores, recompute_scores, recorded_scores

__all__ = ["show_scores", "scores_caption"]


def scores_caption(scores: SelectionScores, recorded_theta_t_rad: float | None) -> str:
    """What the plot shows, and whether it agrees with the fetch (markdown)."""
    if not scores.scene:
        return (f"s(θ) as the fetch's selection recorded it: "
                f"θi = {math.degrees(scores.theta_initial_rad):.0f}°, "
                f"θt = {math.degrees(scores.theta_target_rad):.0f}°")
    text = (f"s(θ) recomputed on scene `{scores.scene}` with the default selection settings "
            "(a recording holds θt, not the scores): "
            f"θi = {math.degrees(scores.theta_initial_rad):.0f}°, "
            f"θt = {math.degrees(scores.theta_target_rad):.0f}°")
    if recorded_theta_t_rad is not None:
        text += (", the recorded θt" if scores.agrees_with(recorded_theta_t_rad) else
                 f"; **the fetch chose {math.degrees(recorded_theta_t_rad):.0f}°** "
                 "(other settings)")
    return text


def show_scores(view: Any, markers: Any, object_name: str, theta_initial_rad: float,
                destination: str = "", selection: Any = None,
                wait: bool = False) -> threading.Thread:
    """Show the plot of the fetch's selection StageResult `selection` on `view` (a FetchView)
    in a thread, recomputing the scores when it holds none; `wait`: join the thread."""
    recorded_theta_t_rad = None if selection is None else float(selection.theta_rad)

    def work() -> None:
        scores = (None if selection is None else
                  recorded_scores(selection, object_name, theta_initial_rad))
        if scores is not None:
            view.set_scores_image(polar_image(scores), scores_caption(scores, None))
            return
        scene = match_scene(markers)
        if scene is None:
            view.plot_md.content = ("s(θ): the furniture is not a packaged scene's, so the "
                                    "scores cannot be recomputed")
            return
        view.plot_md.content = f"s(θ): computing on `{scene}`..."
        try:
            scores = recompute_scores(scene, object_name, theta_initial_rad, destination)
        except Exception as exc:   # shown, not raised: the 3D view stays usable
            view.plot_md.content = f"s(θ): the selection failed: {exc}"
            return
        view.set_scores_image(polar_image(scores), scores_caption(scores, recorded_theta_t_rad))

    thread = threading.Thread(target=work, name="s_theta", daemon=True)
    thread.start()
    if wait:
        thread.join()
    return thread
