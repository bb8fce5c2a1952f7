"""Controllers behind one interface (see base.py) and the factory that builds them from a config."""
