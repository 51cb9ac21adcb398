# Which packaged scene `load_scene()` / `load_scene("default")` / `scripts/fetch` use when none
# is named: the paper's Fig. 3(c), bringing the kettle from the table to the counter.
default_scene: kettle_counter
