"""tempo2 par and tim files: reading and writing."""
