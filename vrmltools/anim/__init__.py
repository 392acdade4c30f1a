"""Animation channels: extraction from ROUTEs, sampling, rebuild and diff."""
