"""What a circuit is: neurons, synapses, plastic synapses and LIF parameters, as typed
data; Oja's rule in numpy; chip-style weight quantisation.  No simulator, no sensor."""
