"""Orchestrator, scenarios, MCAP recorder, replay, analysis and figures, and the vuf command line."""
