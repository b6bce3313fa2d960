"""C sources of the robot plant FMUs and their build script (python -m models.build)."""
