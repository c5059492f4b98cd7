"""The true world: the plant's model (`plant`), its compiled step (`plant_step`), the measurement noise (`noise`)."""
