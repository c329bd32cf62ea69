"""Sticky-glance+: the paper's rule with the failures the benchmark shows fixed.

What it keeps from :class:`~glance_say_bt.intent.StickyGlance` (why sticky-glance is fast):
evidence from the distance and direction trends of each gaze step, confidence that sums that
evidence with step ``Δt``, no fixation threshold in time and no prior on switching — one
sample that enters an object is enough to make it the target.

What it changes (each a failure of the paper's rule on noisy 10 Hz gaze; ``docs/intent.md``):

1. **Outlines inflated by the tracker's noise.** A block of 1.3–1.7° semi-axes under 0.7°
   of white noise loses a fair share of a dwell's samples off its bare outline, and the
   paper's rule reads each as *leaving* (``e = −2``). Here every outline grows by
   ``inflate · σ`` pixels, so a dwell's noisy samples stay inside.
2. **Leaving is graded, approach is weighted by the step's uncertainty.** A sample just past
   the inflated outline may still be noise: its leaving evidence grows with how far outside
   it is (full ``−2`` at ``leave_sigmas · σ``). Distance and direction trends of a step no
   longer than the noise are noise: outside evidence is scaled by ``1 − exp(−s²/2(κσ)²)``.
3. **Neighbour competition.** Inflated outlines of close objects overlap; a sample inside
   several belongs to the nearest (in ``d/ρ``), and the others read it as outside. While the
   gaze is inside an object, no other object gains; while it is inside none, only the
   object(s) with the strongest approach evidence gain.
4. **Pursuit.** ``g(t−1)`` is compared with each object in that object's own frame: it is
   carried by the object's motion since the last sample, so pursuing a moving object reads
   as a dwell, not as a stream of leavings and entries. The test outline is also stretched
   back along the object's motion by ``lag_samples`` of it, for the eye's pursuit lag, and
   a moving object's full leaving lies further out in proportion to its speed.

5. **Noise measured, not assumed** (what the sweep's noise axis broke). ``σ`` is estimated
   online from the median length of the gaze's steps in the frame of the object nearest it
   (for white noise the step is Rayleigh with scale σ√2: median ≈ 1.665 σ; a pursuit's
   motion drops out), never below ``noise_px``. Every σ-scaled quantity above follows it,
   and once σ̂ is well above ``noise_px`` the gaze each object reads is the mean of the last
   ``⌊(σ̂/noise_px)²/smooth_div⌋`` samples (at most ``smooth_max``) in that object's frame.
6. **Pursuit lag** (the lag axis). Each object is matched at the lag that best explains
   the gaze, from 0 to a reach of samples of its motion back (at most ``max_lag_px``): its
   outline swept back along its motion is a capsule in the outline's normalised frame, and
   the evidence is read against the point of its spine nearest the gaze. The reach is the
   lag measured on the committed target (the median of how many samples of its motion the
   gaze trails it) plus ``lag_margin``, at most ``max_lag_samples``: a long reach costs a
   little tracking when the eye does not lag. Lag is counted in samples (the estimator has
   no clock): 3 samples are 0.3 s at 10 Hz.
7. **Calibration bias** (the bias axis). The median offset of the last ``bias_window``
   samples from the centre of the still object nearest them (within ``bias_gate``
   outlines) estimates the tracker's bias, soft-thresholded by ``bias_deadzone_px`` (the
   eye's own landing spread) and not trusted once σ̂ > ``bias_max_noise · noise_px``; the
   samples are read less it.

``σ``'s floor is ``noise_px``, by default 0.7° — the precision the Aria MPS eye gaze
reports — at the default ego camera's 12.8 px/°.

The hypothesis set is the paper's: per object a confidence in ``[0, 1]``, intents are the
objects at or above ``c_min`` (several may hold), the committed target the highest; keys
that appear start at 0, keys that go are dropped, a missing sample changes nothing.

Defaults: fixes 1–4 from a grid search on simulator seeds 10_500–10_519 (the baselines'
tuning seeds, disjoint from the benchmark's 0..99), scored by selection accuracy + tracking
rate; fixes 5–7 chosen on the sweep's points with its seeds 100–105, both gaze models,
against the best baseline at each point — the sweep reports on its seeds 0–2, never tuned
on.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable, Mapping

import numpy as np

from glance_say_bt.camera import Ellipse, Point, ellipse_array
from glance_say_bt.intent.base import ConfidenceEstimator
from glance_say_bt.intent.sticky_glance import _ratio

_TINY = 1e-300
#: 0.7° (Aria MPS eye-gaze precision) at the default ego camera's 12.8 px/°
DEFAULT_NOISE_PX = 0.7 * 12.8


def _positive(name: str, value: float, allow_zero: bool = True) -> float:
    ok = np.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return float(value)


class StickyGlancePlus(ConfidenceEstimator):
    """Sticky-glance with noise-inflated outlines, graded leaving, uncertainty-weighted
    approach evidence, neighbour competition, object-relative and lag-aware pursuit, and the
    tracker's noise and bias measured online.

    Args:
        step: Δt, the confidence gained per unit of evidence per sample (as the paper's).
        c_min: confidence at which an object counts as an intent (as the paper's).
        tau: a jump inside an object longer than this many pixels is an intra-object shift,
            judged by distance alone (as the paper's).
        noise_px: the tracker's noise σ per axis, in pixels.
        inflate: outlines grow by ``inflate · noise_px``.
        leave_sigmas: a sample this many σ beyond the inflated outline is a full leaving
            (``e = −2``); nearer, the leaving evidence is proportionally smaller. 0: any
            sample outside is a full leaving, as in the paper.
        kappa: approach evidence of a step ``s`` is scaled by ``1 − exp(−s² / 2(κσ)²)``.
        lag_samples: the test outline is stretched back along the object's motion by this
            many samples of it (the eye's pursuit lag).
        leave_lag: a moving object's full leaving lies further out by ``leave_lag ·
            lag_samples`` samples of its motion: the eye trails a fast object further.
        max_lag_samples, max_lag_px: how far back along its motion an object is matched
            at most (fix 6); 0 samples: not at all.
        lag_margin, lag_window: the reach is the median lag of the last ``lag_window``
            samples on the committed target plus ``lag_margin`` samples; ``None``: always
            ``max_lag_samples``.
        adapt_noise, noise_window, noise_per_step: σ estimated from the median of the last
            ``noise_window`` object-relative step lengths over ``noise_per_step`` (fix 5).
        smooth_max, smooth_div: the most samples averaged per object under heavy noise, and
            how far above ``noise_px`` σ̂ must be for it (fix 5); ``smooth_max=1``: never.
        bias_window, bias_gate, bias_deadzone_px, bias_max_noise: the calibration-bias
            estimate (fix 7); ``bias_window=0``: none.
    """

    name = "sticky-glance+"

    def __init__(
        self,
        step: float = 0.3,
        c_min: float = 0.3,
        tau: float = 50.0,
        noise_px: float = DEFAULT_NOISE_PX,
        inflate: float = 1.0,
        leave_sigmas: float = 1.0,
        kappa: float = 1.5,
        lag_samples: float = 0.5,
        leave_lag: float = 2.0,
        max_lag_samples: float = 3.0,
        adapt_noise: bool = True,
        noise_window: int = 30,
        noise_per_step: float = 1.665,
        smooth_max: int = 3,
        max_lag_px: float = 2.5 * 12.8,
        smooth_div: float = 2.0,
        bias_window: int = 40,
        bias_gate: float = 2.0,
        bias_deadzone_px: float = 0.5 * 12.8,
        bias_max_noise: float = 1.5,
        lag_margin: float | None = 0.5,
        lag_window: int = 20,
    ) -> None:
        super().__init__(c_min=c_min)
        self.step = _positive("step", step, allow_zero=False)
        self.tau = _positive("tau (pixels)", tau)
        self.noise_px = _positive("noise_px", noise_px)
        self.inflate = _positive("inflate", inflate)
        self.leave_sigmas = _positive("leave_sigmas", leave_sigmas)
        self.kappa = _positive("kappa", kappa)
        self.lag_samples = _positive("lag_samples", lag_samples)
        self.leave_lag = _positive("leave_lag", leave_lag)
        self.max_lag_samples = _positive("max_lag_samples", max_lag_samples)
        if not max_lag_px > 0:
            raise ValueError(f"max_lag_px must be > 0, got {max_lag_px!r}")
        self.max_lag_px = float(max_lag_px)
        self.adapt_noise = bool(adapt_noise)
        if int(noise_window) < 1:
            raise ValueError(f"noise_window must be >= 1, got {noise_window!r}")
        self.noise_window = int(noise_window)
        self.noise_per_step = _positive("noise_per_step", noise_per_step, allow_zero=False)
        self._residuals: deque[float] = deque(maxlen=self.noise_window)
        if int(smooth_max) < 1:
            raise ValueError(f"smooth_max must be >= 1, got {smooth_max!r}")
        self.smooth_max = int(smooth_max)
        self._history: deque[dict[Hashable, complex]] = deque(maxlen=self.smooth_max)
        self._last_offsets: dict[Hashable, complex] = {}
        self.smooth_div = _positive("smooth_div", smooth_div, allow_zero=False)
        if int(bias_window) < 0:
            raise ValueError(f"bias_window must be >= 0, got {bias_window!r}")
        self.bias_window = int(bias_window)
        self.bias_gate = _positive("bias_gate", bias_gate)
        self.bias_deadzone_px = _positive("bias_deadzone_px", bias_deadzone_px)
        self.bias_max_noise = _positive("bias_max_noise", bias_max_noise)
        self._offsets_seen: deque[complex] = deque(maxlen=max(self.bias_window, 1))
        self._bias = 0j
        self.lag_margin = None if lag_margin is None else _positive("lag_margin", lag_margin)
        if int(lag_window) < 1:
            raise ValueError(f"lag_window must be >= 1, got {lag_window!r}")
        self._lags: deque[float] = deque(maxlen=int(lag_window))
        self._sigma = self.noise_px
        self._last_gaze: Point | None = None
        self._last_centres: dict[Hashable, complex] = {}

    @property
    def last_gaze(self) -> Point | None:
        """The last valid sample (g(t−1) for objects seen then, carried by their motion)."""
        return self._last_gaze

    def _step(
        self, gaze: Point, objects: Mapping[Hashable, Ellipse], prev_gaze: Point | None
    ) -> None:
        previous = self._last_gaze
        self._last_gaze = gaze
        keys, arr = ellipse_array(objects)
        centres = arr[:, 0] + 1j * arr[:, 1]
        last = self._last_centres
        self._last_centres = dict(zip(keys, centres.tolist(), strict=True))
        moved = np.array([abs(c - last[k]) if k in last else np.inf
                          for k, c in zip(keys, centres.tolist(), strict=True)])
        g = self._unbiased(complex(*gaze), arr, centres, moved)
        if self.bias_window:  # g(t-1) of the next step is the corrected sample
            self._last_gaze = (g.real, g.imag)
        if self.smooth_max > 1:
            self._history.append(dict(zip(keys, (g - centres).tolist(), strict=True)))
        if previous is None or not keys:  # the first valid sample only sets g(t-1)
            self._last_offsets = dict(zip(keys, (g - centres).tolist(), strict=True))
            return
        seen = np.fromiter((k in last for k in keys), bool, len(keys))
        before = np.array([last.get(k, c) for k, c in zip(keys, centres, strict=True)])
        motion = np.where(seen, centres - before, 0.0)
        p_free = (complex(*prev_gaze) - self._bias if prev_gaze is not None
                  else complex(*previous))
        # g(t-1) in each object's own frame: carried by the object's image motion when it was
        # seen at the last sample (that motion includes the head's, so a reprojected
        # prev_gaze is used only for objects new since then)
        prev = np.where(seen, complex(*previous) + motion, p_free)
        with np.errstate(over="ignore", invalid="ignore"):  # pixels near 1e308: NaN, below
            self._track_noise(g - prev, g - centres)
            here, prev = self._smoothed(keys, centres, g, prev)
            e = self.evidence(arr, motion, prev, here)
        conf = np.fromiter(map(self._confidence.__getitem__, keys), float, len(keys))
        new = np.minimum(np.maximum(conf + self.step * e, 0.0), 1.0)
        new = np.where(np.isnan(new), conf, new)  # overflowing pixels: no evidence
        self._track_lag(keys, centres, motion, g)
        self._confidence = dict(zip(keys, new.tolist(), strict=True))

    def _track_lag(self, keys: list[Hashable], centres: np.ndarray, motion: np.ndarray,
                   g: complex) -> None:
        """How many samples of its motion the gaze trails the committed target (while it
        moves by more than a fifth of σ a sample): the lag matching's reach follows the
        median of the last ``lag_window`` (``lag_margin`` given)."""
        target = self.target
        if self.lag_margin is None or target is None or target not in keys:
            return
        j = keys.index(target)
        m = motion[j]
        if not abs(m) > 0.2 * self._sigma:
            return
        behind = -((g - centres[j]) * m.conjugate()).real / (abs(m) ** 2)
        if np.isfinite(behind):
            self._lags.append(float(np.clip(behind, -2.0, self.max_lag_samples + 2.0)))

    @property
    def lag_reach_samples(self) -> float:
        """How far back along its motion each object is matched now, in samples."""
        return self._lag_reach()

    def _lag_reach(self) -> float:
        """Samples back along its motion an object is matched: ``max_lag_samples``, or with
        ``lag_margin`` the measured lag plus the margin, within ``[0, max_lag_samples]``."""
        if self.lag_margin is None:
            return self.max_lag_samples
        lag = float(np.median(self._lags)) if len(self._lags) >= 5 else 0.0
        return float(np.clip(lag + self.lag_margin, 0.0, self.max_lag_samples))

    def _smoothed(self, keys: list[Hashable], centres: np.ndarray, g: complex,
                  prev: np.ndarray) -> tuple[complex | np.ndarray, np.ndarray]:
        """The gaze and g(t−1) each object's evidence reads. Under noise well above
        ``noise_px`` the gaze is the mean of the last ``m = ⌊(σ̂/noise_px)²⌋`` samples (at
        most ``smooth_max``) in each object's own frame, so a pursuit is not smeared; else
        the sample itself."""
        m = min(self.smooth_max,
                int((self._sigma / max(self.noise_px, _TINY)) ** 2 / self.smooth_div))
        if m <= 1:
            self._last_offsets = dict(zip(keys, (g - centres).tolist(), strict=True))
            return g, prev
        recent = list(self._history)[-m:]
        mean = np.array([np.mean([h[k] for h in recent if k in h]) for k in keys])
        last = self._last_offsets
        prev = np.array([c + last[k] if k in last else p
                         for k, c, p in zip(keys, centres, prev, strict=True)])
        self._last_offsets = dict(zip(keys, mean.tolist(), strict=True))
        return centres + mean, prev

    def _unbiased(self, g: complex, arr: np.ndarray, centres: np.ndarray,
                  moved: np.ndarray) -> complex:
        """The sample less the calibration bias estimated so far (``bias_window`` > 0): the
        median offset of the last ``bias_window`` samples from the centre of the object
        nearest them (in ``d/ρ`` after the current correction), counted only within
        ``bias_gate`` outlines of it and only while that object stands still (``moved``:
        px since the last sample) — people look at a still object's middle on average,
        while a pursuit's offset is the eye's lag, not the tracker's bias."""
        if self.bias_window == 0 or not len(centres) or not np.isfinite(g):
            return g
        corrected = g - self._bias
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            local = (corrected - centres) * np.exp(-1j * arr[:, 4])
            n = np.hypot(local.real / arr[:, 2], local.imag / arr[:, 3])
        j = int(np.nanargmin(n)) if np.isfinite(n).any() else -1
        if j >= 0 and n[j] <= self.bias_gate and moved[j] <= 0.1 * self.noise_px:
            self._offsets_seen.append(g - centres[j])
            if len(self._offsets_seen) >= 10:
                o = np.array(self._offsets_seen)
                b = complex(np.median(o.real), np.median(o.imag))
                # soft threshold: an offset within the dead zone is the eye's own landing
                # spread; under heavy noise the estimate is not trusted at all
                shrink = max(0.0, 1.0 - self.bias_deadzone_px / max(abs(b), _TINY))
                trusted = self._sigma <= self.bias_max_noise * self.noise_px
                self._bias = b * shrink if trusted else 0j
        return g - self._bias

    @property
    def noise_estimate_px(self) -> float:
        """The tracker noise σ in use: ``noise_px``, or with ``adapt_noise`` the running
        estimate from the last ``noise_window`` object-relative steps (never below
        ``noise_px``)."""
        return self._sigma

    def _track_noise(self, steps: np.ndarray, offsets: np.ndarray) -> None:
        """One object-relative step into the noise estimate: the step of the gaze in the
        frame of the object nearest to it (a pursuit's steps are then noise, not motion)."""
        if not self.adapt_noise:
            return
        r = float(np.abs(steps[int(np.argmin(np.abs(offsets)))]))
        if not np.isfinite(r):
            return
        self._residuals.append(r)
        if len(self._residuals) >= min(10, self.noise_window):  # a few steps: no estimate
            est = float(np.median(self._residuals)) / self.noise_per_step
            self._sigma = max(self.noise_px, est)

    def evidence(
        self, arr: np.ndarray, motion: np.ndarray, prev: np.ndarray,
        gaze: complex | np.ndarray,
    ) -> np.ndarray:
        """Evidence in ``[-2, 2]`` per ellipse row for the step ``prev[i] → gaze``.

        ``arr``: ``(N, 5)`` ellipses of the current frame; ``motion``: each centre's image
        motion since the last sample (complex pixels); ``prev``: g(t−1) per object, in the
        current frame (complex pixels); ``gaze``: g(t), one point or one per object.
        """
        sigma = self._sigma
        speed = np.abs(motion)
        stretch = 0.5 * self.lag_samples * speed
        centre = arr[:, 0] + 1j * arr[:, 1] - 0.5 * self.lag_samples * motion
        grow = self.inflate * sigma + stretch
        a = arr[:, 2] + grow
        b = arr[:, 3] + grow
        to_local = np.exp(-1j * arr[:, 4])
        if self.max_lag_samples > 0:
            centre = self._lagged_centre(centre, motion, gaze, to_local, a, b)
        w_off = prev - centre  # g(t-1) from the centre
        g_off = gaze - centre
        lp, lg = w_off * to_local, g_off * to_local
        pu, pv = lp.real / a, lp.imag / b
        gu, gv = lg.real / a, lg.imag / b
        n_p = np.sqrt(pu * pu + pv * pv)
        n_g = np.sqrt(gu * gu + gv * gv)
        in_p = self._claimed(n_p)
        in_g = self._claimed(n_g, keep=in_p)
        d_p, d_g = np.abs(w_off), np.abs(g_off)
        s_vec = gaze - prev
        s_len = np.abs(s_vec)

        # both outside: Eq. 1 and Eq. 2 against the inflated outline, weighted by the step
        e_dist = _ratio(d_p - d_g, d_p - d_p / np.maximum(n_p, _TINY))
        ws = w_off.conjugate() * s_vec  # real: W·s, imag: cross(W, s)
        p2 = n_p * n_p
        w_dot_v = pu * pv * (b - a) * (b + a)
        side = np.sign(ws.imag)
        term = np.where(side == 0.0, -np.abs(w_dot_v), w_dot_v * side)
        k = np.sqrt(np.maximum(p2 - 1.0, 0.0))
        theta = np.maximum(np.arctan2(a * b * p2, k * d_p * d_p - term), _TINY)
        phi = np.arctan2(np.abs(ws.imag), -ws.real)
        e_dir = np.where(s_len > 1e-9, np.clip(1.0 - phi / theta, -1.0, 1.0), 0.0)
        kappa_px = max(self.kappa * sigma, 1e-9)
        weight = 1.0 - np.exp(-0.5 * (s_len / kappa_px) ** 2)
        e = weight * (e_dist + e_dir)
        # passing through an (inflated) outline between two outside samples
        du, dv = gu - pu, gv - pv
        qa = du * du + dv * dv
        half = -(pu * du + pv * dv)
        vertex = (half >= 0.0) & (half <= qa) & (n_p > 1.0) & (n_g > 1.0)
        passing = vertex & (half * half - qa * (p2 - 1.0) > 0.0)
        gap = d_g * (1.0 - 1.0 / np.maximum(n_g, _TINY))  # px beyond the inflated outline
        if self.leave_sigmas > 0:
            reach = self.leave_sigmas * sigma + self.leave_lag * self.lag_samples * speed
            depth = np.clip(gap / (reach + 1e-12), 0.0, 1.0)
        else:
            depth = np.ones_like(gap)
        depth = np.where(n_g <= 1.0, 1.0, depth)  # inside but claimed by a neighbour
        e = np.where(passing, -2.0 * weight, e)

        # inside cases (after the neighbours' competition)
        both = in_p & in_g
        shift = _ratio(d_p - d_g, d_p)
        e = np.where(both, np.where(s_len < self.tau, 1.0, shift), e)
        e = np.where(~in_p & in_g, 2.0, e)
        e = np.where(in_p & ~in_g, -2.0 * depth, e)

        # no gain for an object while the gaze is on another; else only the best approach
        if in_g.any():
            e = np.where(in_g, e, np.minimum(e, 0.0))
        elif (e > 0).any():
            e = np.where(e >= e.max(), e, np.minimum(e, 0.0))
        return np.clip(e, -2.0, 2.0)

    def _lagged_centre(self, centre: np.ndarray, motion: np.ndarray, gaze: complex,
                       to_local: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Each object's centre at the lag (0 to ``max_lag_samples`` samples of its motion
        back) that best explains the gaze: the point of the swept outline's spine nearest the
        gaze in the outline's normalised frame (an affine map keeps the sweep a capsule)."""
        speed = np.abs(motion)
        span_px = np.minimum(self._lag_reach() * speed, self.max_lag_px)
        sweep = -np.where(speed > 0, span_px / np.maximum(speed, _TINY), 0.0) * motion
        back = sweep * to_local
        off = (gaze - centre) * to_local
        bu, bv = back.real / a, back.imag / b
        ou, ov = off.real / a, off.imag / b
        span = bu * bu + bv * bv
        t = np.where(span > 1e-12, (ou * bu + ov * bv) / np.maximum(span, 1e-12), 0.0)
        return centre + np.clip(t, 0.0, 1.0) * sweep

    @staticmethod
    def _claimed(n: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
        """Inside its inflated outline and the nearest (in ``d/ρ``) of those that are;
        an object in ``keep`` (it held g(t−1)) that is still inside keeps the sample, so a
        noisy sample in the overlap of two outlines does not switch between them."""
        inside = n <= 1.0
        if keep is not None and np.count_nonzero(inside & keep):
            inside = inside & keep
        if np.count_nonzero(inside) > 1:
            inside = inside & (n <= n[inside].min())
        return inside

    def _reset_state(self) -> None:
        self._residuals.clear()
        self._history.clear()
        self._last_offsets = {}
        self._offsets_seen.clear()
        self._bias = 0j
        self._lags.clear()
        self._sigma = self.noise_px
        self._last_gaze = None
        self._last_centres = {}
