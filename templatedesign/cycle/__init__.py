"""One periodic cycle: templates, Fourier series, cycle metrics, the energy balance and the
departure of a passive coordinate from its template."""
