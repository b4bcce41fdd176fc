"""Studies built on the simulator: the reproduction of the thesis's chapter 10."""
