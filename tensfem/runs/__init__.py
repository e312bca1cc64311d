"""Runs: one module per kind of analysis (``static``, ``dynamic``, ``self_stress``), the runner that owns a run's
folder and dispatches on the scene's kind (``runner.run_scene``), checkpoints, and the optional extras a run
needs."""
