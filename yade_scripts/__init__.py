"""Generated YADE scripts: templates and the generator."""
