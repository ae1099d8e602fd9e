"""Applications built on the generic core (each imports the core, never the reverse)."""
