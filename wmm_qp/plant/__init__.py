"""The simulated robot (MuJoCo) behind a read-state / send-command interface."""
