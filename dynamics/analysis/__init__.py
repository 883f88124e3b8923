"""Wave analysis of spatio-temporal chain responses (simulated or measured).

Every function accepts a :class:`SpaceTimeField`, an xarray Dataset/DataArray with dimensions
``time`` and ``bead`` (and ``dof``), or a NumPy array (n_time, n_bead) with ``sampling_rate_hz``
and ``spacing_m``. Modules:

* :mod:`.dispersion_map` -- space-time 2D FFT, forward/backward separation;
* :mod:`.group_velocity` -- Hilbert-envelope time of flight per carrier frequency;
* :mod:`.harmonics` -- harmonic amplitudes in reflection-free windows, 2nd-harmonic nodes;
* :mod:`.spectra` -- amplitude / transmission spectra and spectrograms;
* :mod:`.complex_k` -- complex wavenumbers by matrix pencil along the bead index;
* :mod:`.ensemble` -- seeded random per-contact loads, power-averaged maps (disorder studies);
* :mod:`.plots` -- matplotlib figures.
"""
from ._input import AnalysisWarning, SpaceTimeField, as_space_time
from .complex_k import ComplexWavenumbers, complex_wavenumbers, matrix_pencil_poles, monatomic_complex_wavenumber
from .dispersion_map import DispersionMap, directional_components, dispersion_map
from .ensemble import EnsembleMap, average_maps, random_contact_loads
from .group_velocity import (GroupVelocityResult, envelope, group_velocities, group_velocity_time_of_flight,
                             narrowband)
from .harmonics import (HarmonicAmplitudes, ReflectionFreeWindows, h2_detuning, h2_minima_sites,
                        harmonic_amplitudes, monatomic_group_velocity, monatomic_wavenumber, predicted_h2_minima,
                        reflection_free_windows)
from .spectra import Spectrogram, Spectrum, amplitude_spectrum, spectrogram, transmission_spectrum

__all__ = [
    "AnalysisWarning", "SpaceTimeField", "as_space_time",
    "DispersionMap", "dispersion_map", "directional_components",
    "EnsembleMap", "average_maps", "random_contact_loads",
    "GroupVelocityResult", "envelope", "narrowband", "group_velocity_time_of_flight", "group_velocities",
    "HarmonicAmplitudes", "ReflectionFreeWindows", "harmonic_amplitudes", "h2_minima_sites", "h2_detuning",
    "predicted_h2_minima", "reflection_free_windows", "monatomic_wavenumber", "monatomic_group_velocity",
    "Spectrum", "Spectrogram", "amplitude_spectrum", "transmission_spectrum", "spectrogram",
    "ComplexWavenumbers", "complex_wavenumbers", "matrix_pencil_poles", "monatomic_complex_wavenumber",
]
