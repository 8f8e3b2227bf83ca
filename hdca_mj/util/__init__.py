"""Small utilities shared by every layer: atomic writes, data folders, file schemas, float rules, geometry."""
