"""Applications: the episode runner and its monitor, plots, the demo."""
