"""Between sensors and neurons: bindings (sensor channel -> neuron, neuron -> actuator),
rate coding and the encoder.  Pure numpy."""
