"""LVCA: collision avoidance acting on the linear velocity only."""
