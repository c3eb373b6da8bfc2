"""Control theory the laws declare and the studies check, as plain functions of numbers:
describing functions of the switching terms (:mod:`.describing`) and the super-twisting
stability conditions (:mod:`.supertwisting`)."""
