"""Where the project's data lives: the robot files and the shipped task files.

A light module (no import beyond pathlib): the command line's help and the recording
reader use it without loading the robot model or the solvers."""

from __future__ import annotations

from pathlib import Path

PROJECT_DIR = Path(__file__).resolve().parent.parent
ROBOTS_DIR = PROJECT_DIR / "robots"
TASKS_DIR = PROJECT_DIR / "tasks"
DEFAULT_ROBOT = ROBOTS_DIR / "wmm_gen3.toml"
