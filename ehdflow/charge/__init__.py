"""Space-charge models (unipolar injection, bipolar conduction): registered on import."""
