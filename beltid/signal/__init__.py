"""Records -> modal data: the measurement-processing layer.

Everything that turns a measured (or simulated) record into modal data lives here, one idea per
module: amplitude spectra, peaks and the noise floor (:mod:`~beltid.signal.spectrum`), ESPRIT
(:mod:`~beltid.signal.esprit`), damped-sinusoid least squares (:mod:`~beltid.signal.damped_sinusoids`),
span natural-frequency extraction (:mod:`~beltid.signal.frequencies`), the belt-weight decay fit
(:mod:`~beltid.signal.decay`), Welch H1/H2 with coherence and error estimates
(:mod:`~beltid.signal.h1`) and the circle fit (:mod:`~beltid.signal.circle_fit`).

The layer knows no model and no fit: it imports only the bottom layer (record types of
:mod:`beltid.io.types`, the result type, units, errors, defaults). Measured files and the virtual
rig's records (:mod:`beltid.models.virtual_rig`) go through the same functions.
"""

from beltid.signal.damped_sinusoids import DampedSinusoidFit, damped_sinusoids, fit_damped_sinusoids
from beltid.signal.esprit import EspritResult, esprit, model_order
from beltid.signal.frequencies import (FrequencyExtraction, SensorSpectrum, extract_frequencies,
                                       first_estimates, frequencies_result)
from beltid.signal.spectrum import (SpectralPeaks, amplitude_spectrum, detection_threshold,
                                    find_spectral_peaks, interpolate_peaks, noise_colour, noise_floor)

__all__ = [
    "amplitude_spectrum", "interpolate_peaks", "noise_floor", "detection_threshold",
    "find_spectral_peaks", "SpectralPeaks", "esprit", "EspritResult", "model_order",
    "damped_sinusoids", "fit_damped_sinusoids", "DampedSinusoidFit", "first_estimates",
    "extract_frequencies", "FrequencyExtraction", "SensorSpectrum", "frequencies_result",
    "noise_colour",
]
