"""The fetch as a sequence of stages with one fallback rule: the only definition of what runs
after what, what falls back to a direct grasp and what is retried (`sequence`, `rules`), run
by the library's `plan_fetch` (`pipeline`) and by the orchestrator node alike."""
from pregrasp_planner.task.pipeline import FetchPlan, PipelineConfig, StagePlan, plan_fetch
from pregrasp_planner.task.rules import direct_configurations
from pregrasp_planner.task.sequence import FetchOutcome, FetchRequest, FetchStages, run_fetch

__all__ = ["FetchOutcome", "FetchPlan", "FetchRequest", "FetchStages", "PipelineConfig",
           "StagePlan", "direct_configurations", "plan_fetch", "run_fetch"]
