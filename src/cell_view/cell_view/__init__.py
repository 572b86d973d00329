"""cell_view: the running cell in Foxglove (the live_view node) and what it draws (scene)."""
