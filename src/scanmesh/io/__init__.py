"""Reading clouds and meshes, one module per format behind ``load``, and writing outputs."""
