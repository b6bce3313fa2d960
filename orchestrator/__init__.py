"""Fixed-step co-simulation master: operators -> LVCA -> haptic -> plant FMUs."""
