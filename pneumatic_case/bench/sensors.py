"""Sensors and sampling of the bench: quantisation, ADC, hold, filtered derivative.

The controller runs every ``Ts`` (1 ms by default, an assumption): it reads a
position quantised to 5 micrometres and two pressures through 12-bit ADCs
over 0-10 bar, estimates the velocity by a filtered derivative of the
quantised position, and its outputs are held constant between samples
(zero-order hold).

Examples
--------
>>> from pneumatic_case.bench.sensors import PositionSensor, quantize
>>> float(quantize(0.123456, 0.001))
0.123
>>> float(PositionSensor(5e-6).measure(1.2e-5))
1e-05
"""

import math

import numpy as np
import scipy.signal

from bondgraph.exceptions import ModelError

__all__ = [
    "quantize",
    "PositionSensor",
    "PressureSensor",
    "sample_times",
    "ZeroOrderHold",
    "DerivativeFilter",
    "MeasurementChain",
]


def quantize(x, step):
    """Round ``x`` to the nearest multiple of ``step``.

    Parameters
    ----------
    x : float or array_like
        Values.
    step : float
        Quantum, ``>= 0``; ``0`` returns ``x`` unchanged.

    Returns
    -------
    numpy.ndarray or float

    Raises
    ------
    ModelError
        If ``step`` is negative or not finite.

    Examples
    --------
    >>> from pneumatic_case.bench.sensors import quantize
    >>> quantize([0.4, 0.6, -1.2], 0.5).tolist()
    [0.5, 0.5, -1.0]
    """
    if not (math.isfinite(step) and step >= 0):
        raise ModelError(f"quantisation step must be finite and >= 0 (got {step!r})")
    x = np.asarray(x, dtype=float)
    if step == 0:
        return x[()] if x.ndim == 0 else x.copy()
    out = step * np.round(x / step)
    return out[()] if out.ndim == 0 else out


class PositionSensor:
    """Position sensor with a resolution ``quantum`` (m), no range limit.

    Parameters
    ----------
    quantum : float
        Resolution (m), ``>= 0``.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> from pneumatic_case.bench.sensors import PositionSensor
    >>> sensor = PositionSensor.from_parameters(CylinderParameters())
    >>> sensor.measure([0.0, 3e-6, -0.1500026]).round(9).tolist()
    [0.0, 5e-06, -0.150005]
    """

    def __init__(self, quantum):
        if not (math.isfinite(quantum) and quantum >= 0):
            raise ModelError(f"PositionSensor.quantum must be finite and >= 0 (got {quantum!r})")
        self.quantum = float(quantum)

    @classmethod
    def from_parameters(cls, params):
        """The sensor of ``params.position_quantum``."""
        return cls(params.position_quantum)

    def measure(self, y):
        """Quantised position (m)."""
        return quantize(y, self.quantum)

    def __repr__(self):
        return f"PositionSensor(quantum={self.quantum!r})"


class PressureSensor:
    """Pressure sensor read through an ADC of ``bits`` over ``[p_min, p_max]``.

    Codes are ``round((p - p_min) / lsb)`` saturated to ``[0, 2**bits - 1]``
    with ``lsb = (p_max - p_min) / 2**bits``; the measurement is
    ``p_min + code * lsb``.

    Parameters
    ----------
    bits : int
        ADC resolution.
    p_min, p_max : float
        Range (Pa, absolute).

    Examples
    --------
    >>> from pneumatic_case.bench.sensors import PressureSensor
    >>> sensor = PressureSensor(12, 0.0, 10e5)
    >>> sensor.lsb
    244.140625
    >>> sensor.code([-1e5, 7e5, 20e5]).tolist()
    [0, 2867, 4095]
    """

    def __init__(self, bits, p_min, p_max):
        if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)) or not 1 <= bits <= 32:
            raise ModelError(f"PressureSensor.bits must be an integer in [1, 32] (got {bits!r})")
        if not (math.isfinite(p_min) and math.isfinite(p_max) and p_max > p_min):
            raise ModelError(
                f"PressureSensor range must satisfy p_min < p_max (got p_min={p_min!r}, p_max={p_max!r})"
            )
        self.bits = int(bits)
        self.p_min = float(p_min)
        self.p_max = float(p_max)
        self.lsb = (self.p_max - self.p_min) / 2**self.bits
        self.max_code = 2**self.bits - 1

    @classmethod
    def from_parameters(cls, params):
        """The sensor of ``params`` (``pressure_adc_bits`` over the sensor range)."""
        return cls(params.pressure_adc_bits, params.pressure_sensor_min, params.pressure_sensor_max)

    def code(self, p):
        """ADC codes (integers) of the pressures ``p``.

        Examples
        --------
        >>> from pneumatic_case.bench.sensors import PressureSensor
        >>> int(PressureSensor(12, 0.0, 10e5).code(1e5))
        410
        """
        codes = np.round((np.asarray(p, dtype=float) - self.p_min) / self.lsb)
        codes = np.clip(codes, 0, self.max_code).astype(np.int64)
        return codes[()] if codes.ndim == 0 else codes

    def measure_scalar(self, p):
        """:meth:`measure` for one float, without numpy (the controller's hot path).

        Examples
        --------
        >>> from pneumatic_case.bench.sensors import PressureSensor
        >>> PressureSensor(12, 0.0, 10e5).measure_scalar(1e5)
        100097.65625
        """
        code = round((p - self.p_min) / self.lsb)
        code = 0 if code < 0 else (self.max_code if code > self.max_code else code)
        return self.p_min + code * self.lsb

    def measure(self, p):
        """Measured pressures (Pa): quantised and saturated.

        Examples
        --------
        >>> from pneumatic_case.bench.sensors import PressureSensor
        >>> PressureSensor(12, 0.0, 10e5).measure([1e5, 11e5]).tolist()
        [100097.65625, 999755.859375]
        """
        return self.p_min + self.code(p) * self.lsb

    def __repr__(self):
        return f"PressureSensor(bits={self.bits!r}, p_min={self.p_min!r}, p_max={self.p_max!r})"


def sample_times(t_end, Ts):
    """Sampling instants ``0, Ts, 2 Ts, ...`` up to ``t_end`` (included when it is one).

    Computed as ``k * Ts`` (no accumulated rounding); ``t_end`` counts as a
    sampling instant when within ``1e-9 Ts`` of one.

    Parameters
    ----------
    t_end : float
        Final time (s), ``>= 0``.
    Ts : float
        Sampling period (s), ``> 0``.

    Returns
    -------
    numpy.ndarray

    Examples
    --------
    >>> from pneumatic_case.bench.sensors import sample_times
    >>> sample_times(0.003, 1e-3).tolist()
    [0.0, 0.001, 0.002, 0.003]
    >>> len(sample_times(5.0, 1e-3))
    5001
    """
    if not (math.isfinite(Ts) and Ts > 0):
        raise ModelError(f"sampling period Ts must be > 0 (got {Ts!r})")
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ModelError(f"t_end must be finite and >= 0 (got {t_end!r})")
    count = int(math.floor(t_end / Ts + 1e-9))
    return Ts * np.arange(count + 1)


class ZeroOrderHold:
    """Piecewise-constant signal from samples: ``value(t) = values[k]`` on ``[t0 + k Ts, t0 + (k+1) Ts)``.

    How the sampled controller drives the continuous plant: the command
    computed at instant ``k`` is held until instant ``k + 1``. Before ``t0``
    the first sample is held, after the last instant the last one.

    Parameters
    ----------
    Ts : float
        Sampling period (s).
    values : array_like
        Samples, shape ``(n,)`` or ``(n, m)`` for ``m`` channels.
    t0 : float, optional
        Time of the first sample (s).

    Examples
    --------
    >>> from pneumatic_case.bench.sensors import ZeroOrderHold
    >>> hold = ZeroOrderHold(1e-3, [0.0, 1.0, 2.0])
    >>> hold([0.0, 0.0005, 0.001, 0.0019, 0.5]).tolist()
    [0.0, 0.0, 1.0, 1.0, 2.0]
    """

    def __init__(self, Ts, values, t0=0.0):
        if not (math.isfinite(Ts) and Ts > 0):
            raise ModelError(f"ZeroOrderHold.Ts must be > 0 (got {Ts!r})")
        self.Ts = float(Ts)
        self.t0 = float(t0)
        self.values = np.asarray(values, dtype=float)
        if self.values.ndim == 0 or len(self.values) == 0:
            raise ModelError("ZeroOrderHold needs at least one sample")

    def index(self, t):
        """Index of the sample held at ``t``.

        Examples
        --------
        >>> from pneumatic_case.bench.sensors import ZeroOrderHold
        >>> ZeroOrderHold(0.1, [1.0, 2.0]).index([0.0, 0.3]).tolist()
        [0, 1]
        """
        k = np.floor((np.asarray(t, dtype=float) - self.t0) / self.Ts + 1e-9).astype(np.int64)
        return np.clip(k, 0, len(self.values) - 1)

    def __call__(self, t):
        """Held value(s) at ``t``."""
        return self.values[self.index(t)]

    def __repr__(self):
        return f"ZeroOrderHold(Ts={self.Ts!r}, n_samples={len(self.values)}, t0={self.t0!r})"


class DerivativeFilter:
    """Discrete filtered differentiator, updated once per sample.

    The continuous prototype is ``H(s) = s / (tau s + 1)`` (``order=1``,
    ``tau = 1 / omega_c``) or ``H(s) = omega_c**2 s / (s**2 + 2 zeta omega_c s
    + omega_c**2)`` (``order=2``), with ``omega_c = 2 pi cutoff``; it is
    discretised by the bilinear (Tustin) transform, which maps a sampled ramp
    to its exact slope in steady state. The state starts at rest on the first
    sample (zero estimated velocity, no initial kick).

    Parameters
    ----------
    Ts : float
        Sampling period (s).
    cutoff : float
        Cutoff frequency (Hz), below the Nyquist frequency ``1 / (2 Ts)``.
    order : {1, 2}, optional
        Order of the low-pass part.
    damping : float, optional
        Damping ratio of the second-order filter.

    Examples
    --------
    >>> import numpy as np
    >>> from pneumatic_case.bench.sensors import DerivativeFilter
    >>> f = DerivativeFilter(1e-3, 50.0)
    >>> estimates = [f.update(0.2 * k * 1e-3) for k in range(200)]
    >>> round(estimates[-1], 9)
    0.2
    """

    def __init__(self, Ts, cutoff, *, order=2, damping=0.7):
        if not (math.isfinite(Ts) and Ts > 0):
            raise ModelError(f"DerivativeFilter.Ts must be > 0 (got {Ts!r})")
        if not (math.isfinite(cutoff) and 0 < cutoff < 0.5 / Ts):
            raise ModelError(
                f"DerivativeFilter.cutoff must be in (0, {0.5 / Ts:g}) Hz, below Nyquist (got {cutoff!r})"
            )
        if order not in (1, 2):
            raise ModelError(f"DerivativeFilter.order must be 1 or 2 (got {order!r})")
        if not damping > 0:
            raise ModelError(f"DerivativeFilter.damping must be > 0 (got {damping!r})")
        self.Ts = float(Ts)
        self.cutoff = float(cutoff)
        self.order = order
        self.damping = float(damping)
        w = 2.0 * math.pi * self.cutoff
        if order == 1:
            numerator, denominator = [1.0, 0.0], [1.0 / w, 1.0]
        else:
            numerator, denominator = [w**2, 0.0], [1.0, 2.0 * self.damping * w, w**2]
        b, a = scipy.signal.bilinear(numerator, denominator, fs=1.0 / self.Ts)
        self.b = b / a[0]
        self.a = a / a[0]
        self._zi_unit = scipy.signal.lfilter_zi(self.b, self.a)
        self._b_list = [float(v) for v in self.b]
        self._a_list = [float(v) for v in self.a]
        self._state = None

    def reset(self, y0=None):
        """Forget the past; the next sample (or ``y0`` now) is taken as rest.

        Examples
        --------
        >>> from pneumatic_case.bench.sensors import DerivativeFilter
        >>> f = DerivativeFilter(1e-3, 50.0)
        >>> f.reset(0.1)
        >>> abs(f.update(0.1)) < 1e-12
        True
        """
        self._state = None if y0 is None else self._zi_unit * float(y0)

    def update(self, y):
        """Feed one sample; return the velocity estimate at that instant.

        Examples
        --------
        >>> from pneumatic_case.bench.sensors import DerivativeFilter
        >>> f = DerivativeFilter(1e-3, 50.0, order=1)
        >>> f.update(0.0), round(f.update(1e-3), 3)
        (0.0, 0.272)
        """
        y = float(y)
        if self._state is None:
            self._state = self._zi_unit * y
        # one step of the transposed direct form II (what lfilter computes),
        # in plain floats: this runs every controller sample
        b, a, z = self._b_list, self._a_list, [float(v) for v in self._state]
        out = b[0] * y + z[0]
        n = len(z)
        for i in range(n):
            z[i] = b[i + 1] * y - a[i + 1] * out + (z[i + 1] if i + 1 < n else 0.0)
        self._state = np.array(z)
        return out

    def filter(self, samples):
        """Velocity estimates for a whole sequence, from rest on its first sample.

        Pure: does not change the filter's own state.

        Examples
        --------
        >>> import numpy as np
        >>> from pneumatic_case.bench.sensors import DerivativeFilter
        >>> f = DerivativeFilter(1e-3, 50.0)
        >>> v = f.filter(0.3 * 1e-3 * np.arange(300))
        >>> round(float(v[-1]), 9)
        0.3
        """
        samples = np.asarray(samples, dtype=float)
        if samples.size == 0:
            return samples.copy()
        out, _ = scipy.signal.lfilter(self.b, self.a, samples, zi=self._zi_unit * samples[0])
        return out

    def __repr__(self):
        return (
            f"DerivativeFilter(Ts={self.Ts!r}, cutoff={self.cutoff!r}, order={self.order!r}, "
            f"damping={self.damping!r})"
        )


class MeasurementChain:
    """What the controller reads: position and pressures through noisy, quantised sensors.

    Each reading adds zero-mean Gaussian noise to the true value, then goes
    through the sensor (quantisation, ADC saturation). The noise is drawn
    from a seeded generator in blocks, so a run is reproducible and the
    per-sample cost stays small.

    Parameters
    ----------
    position_sensor : PositionSensor or None
        None for an ideal (unquantised) reading.
    pressure_sensor : PressureSensor or None
        Both chambers' sensor; None for ideal readings.
    position_noise_std, pressure_noise_std : float, optional
        Noise standard deviations (m, Pa), ``>= 0``.
    position_offset : float, optional
        Zero offset of the position sensor (m).
    pressure_offsets, pressure_gain_errors : (float, float), optional
        Offsets (Pa) and relative gain errors of the pressure sensors P, N.
    seed : int, optional
        Seed of the noise generator.

    Examples
    --------
    >>> from pneumatic_case.bench.sensors import MeasurementChain, PositionSensor, PressureSensor
    >>> chain = MeasurementChain(PositionSensor(5e-6), PressureSensor(12, 0.0, 10e5))
    >>> chain.read(1.2e-5, 1e5, 2e5)
    (1e-05, 100097.65625, 199951.171875)
    >>> noisy = MeasurementChain(None, None, position_noise_std=1e-6, seed=3)
    >>> noisy.read(0.0, 1e5, 1e5) == MeasurementChain(None, None, position_noise_std=1e-6, seed=3).read(0.0, 1e5, 1e5)
    True
    """

    _BLOCK = 4096

    def __init__(self, position_sensor, pressure_sensor, *, position_noise_std=0.0, pressure_noise_std=0.0, seed=0,
                 position_offset=0.0, pressure_offsets=(0.0, 0.0), pressure_gain_errors=(0.0, 0.0)):
        for name, value in (("position_noise_std", position_noise_std), ("pressure_noise_std", pressure_noise_std)):
            if not (math.isfinite(value) and value >= 0):
                raise ModelError(f"MeasurementChain.{name} must be finite and >= 0 (got {value!r})")
        self.position_sensor = position_sensor
        self.pressure_sensor = pressure_sensor
        self.position_noise_std = float(position_noise_std)
        self.pressure_noise_std = float(pressure_noise_std)
        self.seed = seed
        self.position_offset = float(position_offset)
        self.pressure_offsets = tuple(float(v) for v in pressure_offsets)
        self.pressure_gains = tuple(1.0 + float(v) for v in pressure_gain_errors)
        self._biased = bool(self.position_offset or any(self.pressure_offsets) or any(pressure_gain_errors))
        self._rng = np.random.default_rng(seed)
        self._noise = []
        self._next = 0

    @classmethod
    def from_plant_parameters(cls, plant_params, *, seed=0):
        """The chain of a :class:`pneumatic_case.bench.plant.PlantParameters`.

        Examples
        --------
        >>> from pneumatic_case.bench.plant import PlantParameters
        >>> from pneumatic_case.bench.sensors import MeasurementChain
        >>> MeasurementChain.from_plant_parameters(PlantParameters(quantise=False)).position_sensor is None
        True
        """
        c = plant_params.cylinder
        quantised = plant_params.quantise
        return cls(PositionSensor.from_parameters(c) if quantised else None,
                   PressureSensor.from_parameters(c) if quantised else None,
                   position_noise_std=plant_params.position_noise_std,
                   pressure_noise_std=plant_params.pressure_noise_std, seed=seed,
                   position_offset=plant_params.position_offset, pressure_offsets=plant_params.pressure_offsets,
                   pressure_gain_errors=plant_params.pressure_gain_errors)

    def _draw(self):
        if self._next >= len(self._noise):
            block = self._rng.standard_normal((self._BLOCK, 3))
            block[:, 0] *= self.position_noise_std
            block[:, 1:] *= self.pressure_noise_std
            self._noise = block.tolist()
            self._next = 0
        row = self._noise[self._next]
        self._next += 1
        return row

    def read(self, y, P_P, P_N):
        """Measured ``(y, P_P, P_N)`` (m, Pa, Pa) from the true values.

        Each reading is ``(1 + gain error) x + offset``, plus noise, through the sensor.
        """
        if self._biased:
            y = y + self.position_offset
            P_P = self.pressure_gains[0] * P_P + self.pressure_offsets[0]
            P_N = self.pressure_gains[1] * P_N + self.pressure_offsets[1]
        if self.position_noise_std or self.pressure_noise_std:
            ny, nP, nN = self._draw()
            y, P_P, P_N = y + ny, P_P + nP, P_N + nN
        if self.position_sensor is not None:
            q = self.position_sensor.quantum
            y = q * round(y / q) if q > 0 else y
        if self.pressure_sensor is not None:
            P_P = self.pressure_sensor.measure_scalar(P_P)
            P_N = self.pressure_sensor.measure_scalar(P_N)
        return float(y), float(P_P), float(P_N)

    def __repr__(self):
        return (f"MeasurementChain({self.position_sensor!r}, {self.pressure_sensor!r}, "
                f"position_noise_std={self.position_noise_std!r}, pressure_noise_std={self.pressure_noise_std!r}, "
                f"seed={self.seed!r})")
