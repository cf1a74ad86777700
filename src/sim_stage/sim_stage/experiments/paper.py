"""What Roy & Whitcomb (IEEE T-RA 2002) reported, as data, so tools can print it beside ours.

Outer-loop results (DESIGN section 8). The sine test is f_d(t) = 0.3 + 0.2 sin(2 pi f t) N,
k_f = 0.5, alpha = 1.0, exact gamma; errors are peak relative errors in % of the amplitude.
``None`` means the paper gives no number for that case. "About" figures are read off the
paper's plots; "below" figures are upper bounds.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Reported:
    """One reported figure: value, whether it is an upper bound, and where it came from."""

    value_pct: float
    upper_bound: bool
    source: str

    def describe(self) -> str:
        return f'{"<" if self.upper_bound else "~"}{self.value_pct:g} %'


SINE_PEAK_ERROR: dict[tuple[str, float], Reported] = {
    ('spr', 0.5): Reported(10.0, False, 'sine test at 0.5 Hz: SPR about +-10 %'),
    ('ttc', 0.5): Reported(2.5, False, 'sine test at 0.5 Hz: TTC about +-2.5 %'),
    ('ttca', 0.5): Reported(2.0, True, 'sine test at 0.5 Hz: TTCA below +-2 %'),
    ('spr', 3.0): Reported(45.0, False, 'sine sweep: SPR grows to about +-45 % at 3 Hz'),
    ('ttc', 3.0): Reported(10.0, True, 'sine sweep: TTC stays within about +-10 %'),
    ('ttca', 3.0): Reported(10.0, True, 'sine sweep: TTCA stays within about +-10 %'),
}

STEP_GAINS = (0.025, 0.05, 0.075, 0.1, 0.2, 0.5)
"""k_f values of the paper's 0.5 N step experiment (first-order responses, tau ~ 1/(k k_f))."""

STEP_STEADY_ERROR_PCT_AT_KF_0_5 = Reported(0.3, True, 'step of 0.5 N at k_f = 0.5: steady error below 0.3 %')


def sine_peak_error(controller: str, frequency_hz: float) -> Reported | None:
    """The paper's peak error for a sine-test case, if it reports one."""
    return SINE_PEAK_ERROR.get((controller, round(frequency_hz, 6)))
