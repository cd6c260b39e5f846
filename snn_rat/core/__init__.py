"""Config loading and validation, seeding, bundled resources and the time base: the layer
every other one stands on.  numpy and the standard library only."""
