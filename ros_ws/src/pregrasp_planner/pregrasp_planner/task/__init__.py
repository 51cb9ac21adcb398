"""The fetch as a sequence of stages with one fallback rule: the only definition of what runs
after what, what falls back to a direct grasp and what is retried."""
from pregrasp_planner.task.pipeline import FetchPlan, PipelineConfig, StagePlan, plan_fetch

__all__ = ["FetchPlan", "PipelineConfig", "StagePlan", "plan_fetch"]
