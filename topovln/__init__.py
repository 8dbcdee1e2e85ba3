"""topovln: vision-and-language navigation with topological maps on TorchRL."""

__version__ = "0.1.0"
