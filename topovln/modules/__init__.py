"""Torch modules (planner, controller) that policies wrap as TensorDictModules."""
