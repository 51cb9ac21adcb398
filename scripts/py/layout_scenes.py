"""Place each scene's object by the layout rule of issue 12 (pregrasp_planner.scene_layout).

  scripts/layout_scenes            check: print each scene's rule distance beside the committed
                                   one; exit 1 if a scene file differs
  scripts/layout_scenes --write    rewrite the pivot_xy_world line of each differing file

Run it after changing anything the rule depends on (the robot's body, the grasp regions, the
furniture, the IK or the collision checks); the tests fail until the files agree again.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from wam_description.scene import available_scenes, load_scene, scene_path

from pregrasp_planner.scene_layout import LayoutResult, layout_object, pivot_in_base

#: Millimetres: the files keep three decimals.
TOLERANCE_M = 5e-4


def rewrite_pivot(path: Path, result: LayoutResult) -> None:
    """Replace the object's ``pivot_xy_world`` line (value and comment) in the scene file."""
    lines = path.read_text().splitlines(keepends=True)
    start = next(i for i, ln in enumerate(lines)
                 if re.match(rf"^\s+{re.escape(result.object_name)}:\s*(#.*)?$", ln))
    for i in range(start + 1, len(lines)):
        m = re.match(r"^(\s+)pivot_xy_world:", lines[i])
        if m:
            x, y = result.pivot_xy_world
            value = f"{m.group(1)}pivot_xy_world: [{x:.3f}, {y:.3f}]"
            lines[i] = (f"{value:<37s}# scripts/layout_scenes: {result.distance_m:.2f} m in front "
                        f"of herb_base, {result.lateral_m:+.3f} m to its left\n")
            path.write_text("".join(lines))
            return
    raise ValueError(f"{path}: no pivot_xy_world line under {result.object_name!r}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--write", action="store_true", help="rewrite differing scene files")
    parser.add_argument("--scenes", nargs="*", default=list(available_scenes()))
    args = parser.parse_args()
    differing = 0
    for name in args.scenes:
        scene = load_scene(name)
        result = layout_object(scene)
        committed_m, _ = pivot_in_base(scene, result.object_name)
        last = result.placements[-1]
        ok = abs(committed_m - result.distance_m) <= TOLERANCE_M
        print(f"{name:20s} {result.object_name:13s} rule {result.distance_m:.3f} m, file "
              f"{committed_m:.3f} m {'ok' if ok else 'DIFFERS'}; {len(result.placements)} "
              f"placements from {result.placements[0].distance_m:.2f} m, direct grasps with the "
              f"handle away: {', '.join(str(p.configurations) for p in result.placements)} "
              f"({last.reason})")
        if not ok:
            differing += 1
            if args.write:
                rewrite_pivot(scene_path(name), result)
                print(f"  wrote {scene_path(name)}")
    return 1 if differing and not args.write else 0


if __name__ == "__main__":
    sys.exit(main())
