"""Every claim the thesis makes in its abstract, chapter summaries and results sections, each
with its sentence quoted verbatim, what jaxctrl measures, and the verdict rule and test written
before any run; `claims.claims(results)` applies them.

A claim's `printed` scorer asks the same question of the thesis's own printed tables: does the
thesis's data support its sentence? `EXTRAS` are jaxctrl's own checks, marked as such.
"""

from __future__ import annotations

import dataclasses

ALPHA = 0.05  # every test's significance level


@dataclasses.dataclass(frozen=True)
class Claim:
    id: str
    quote: str  # the thesis's sentence, verbatim
    section: str
    measures: str  # what jaxctrl measures
    rule: str  # the verdict rule
    test: str  # the statistical test (or "count")
    judge: str  # the function of `claims` that judges it from a run's results
    printed: str = ""  # the function of `printed_claims` that judges it from the printed tables
    kind: str = "thesis"  # "thesis", or "jaxctrl extra"


PAIRED_RULE = ("the paired rule: holds when the claimed side's J is at or below the other's "
               "(ties within 0.1 %) in every pair and, with 6 or more pairs, the Wilcoxon test "
               f"rejects at {ALPHA}; partly holds when it is in at least half; does not hold "
               "otherwise")
COUNT_RULE = "the count rule: holds when every case holds, partly holds when at least half do"
_PAIRED = "Wilcoxon signed-rank, two-sided, on the paired log J"
_DIRECTION = "the paired rule"

_SLIDING = ("the measured sliding time, from |s| <= phi until |e| settles, on otdirm_ch5 "
            "without disturbance (reaching_times), beside (5.18) / (5.77) / (5.135) as printed: ")
_WITHIN = "within a factor 1.5 of the printed time on every link"
PRINTED_TIMES = {"tsmc": (0.0621, 0.0642, 0.0639), "btsmc": (0.0422, 0.0405, 0.0438),
                 "ibtsmc": (0.0327, 0.031, 0.0343)}

CLAIMS = (
    Claim("ga_over_fminsearch",
          "GA tuning algorithm provides better stability, minimum tracking error and good "
          "disturbance rejection over Fminsearch tuning algorithm.", "§2.8",
          "J of GA against Nelder-Mead (fminsearch) for PD and PID on the single link, each "
          "criterion (study.single_pd_pid)", "GA's J <= Nelder-Mead's; " + _DIRECTION, _PAIRED,
          "ga_over_fminsearch", "ga_over_fminsearch"),
    Claim("iste_minimum_ch2",
          "The tracking of robot manipulator by considering ISTE control strategy provides "
          "minimum objective function value in comparison with IATE and ISE.", "§2.8",
          "J of the ISTE tuning against the ISE and IATE tunings of the same controller and "
          "tuner (study.single_pd_pid)", "J(ISTE) < J(ISE) and J(ISTE) < J(IATE) in every "
          "(controller, tuner)", "count",
          "iste_minimum_ch2", "iste_minimum_ch2"),
    Claim("pso_pid_minimum",
          "PSO based PID tuning parameters gives minimum tracking error and good disturbance "
          "rejection.", "§2.8", "J of PSO against GA and Nelder-Mead for PID on the single "
          "link, each criterion (study.single_pd_pid)",
          "PSO's J <= GA's and Nelder-Mead's; " + _DIRECTION, _PAIRED, "pso_pid_minimum"),
    Claim("pid_over_pd",
          "From these tables, it is noticed that PID controller gives minimum objective "
          "function value than the PD controller.", "§2.7",
          "J of PID against PD, same tuner and criterion (study.single_pd_pid)",
          "PID's J <= PD's; " + _DIRECTION, _PAIRED, "pid_over_pd", "pid_over_pd"),
    Claim("bsmc_over_pid",
          "The objective values which are provided by BSMC are very less in comparison with "
          "PID controller objective values.", "§2.7",
          "J (ISTE, PSO) of BSMC against PID at each disturbance level (study.single_levels, "
          "study.bsmc_levels)", "BSMC's J < PID's at every level; " + _DIRECTION, _PAIRED,
          "bsmc_over_pid", "bsmc_over_pid"),
    Claim("pid_rejection_decreases",
          "From this figure, it is inferred that with the increase in the disturbance levels, "
          "the disturbance rejection capacity is decreasing.", "§2.3 (Figs 2.3-2.8)",
          "J of the PID tunings (GA, ISTE) over 0-50 % (study.single_levels)",
          "J rises with the level in every step",
          "count", "pid_rejection_decreases", "pid_rejection_decreases"),
    Claim("bsmc_rejection_improves",
          "Figure 2.12 shows the error response plot for various disturbance conditions and it "
          "is inferred that the disturbance rejection capacity has improved with increase in "
          "disturbance levels.", "§2.7 (Fig 2.12)",
          "J of the BSMC tunings over 0-50 % (study.bsmc_levels)",
          "J does not rise with the level in any step", "count",
          "bsmc_rejection_improves", "bsmc_rejection_improves"),
    Claim("absmc_robust",
          "ANFIS adaptive BSMC controller is robust while considering the uncertainties in the "
          "system parameters and disturbances in the input torque.", "§2.8",
          "ABSMC's worst-joint tail RMS error (last 20 %) on plants with every parameter x "
          "U[0.9, 1.1], at 0, 10, 50 % (robustness.adaptive)",
          "below 1e-2 rad in every draw at every level", "count", "absmc_robust"),
    Claim("apidsmcb_robust",
          "The proposed neuro-fuzzy-based adaptive controller offers several advantages such as "
          "the consistent estimation and considerable robustness to parameter variation and "
          "external disturbance.", "Abstract",
          "ANFIS-APIDSMCB's worst-joint tail RMS error on 2-DOF plants with every parameter x "
          "U[0.9, 1.1], at 5 and 10 % (robustness.adaptive)",
          "below 1e-2 rad in every draw at every level", "count", "apidsmcb_robust"),
    Claim("gauss2mf_least_error",
          "From Table 2.6.1, it is observed that the ‘gauss2mf’ membership function provides "
          "minimum training error for all three cases.", "§2.6",
          "ANFIS training RMSE per membership function (study.scheduling)",
          "gauss2mf has the least RMSE for every gain of every data set", "count", "gauss2mf_least_error", "gauss2mf_least_error"),
    Claim("iste_minimum_ch3",
          "Simulation results show that the ISTE control strategy provides minimum objective "
          "function value compared to ISE and IATE.", "§3.6",
          "J of the 2-DOF PID tunings (PSO) per criterion (study.two_link_pid)",
          "J(ISTE) < J(ISE) and J(ISTE) < J(IATE) at every level",
          "count", "iste_minimum_ch3", "iste_minimum_ch3"),
    Claim("smcb_least_error",
          "From these figures, it is clear that the tracking error is minimum for SMCB "
          "compared to conventional PID and SMC.", "§3.4 (Figs 3.4-3.10)",
          "ISTE of SMCB, PID and SMC at their defaults on the 2-DOF arm (figures.chapter3)",
          "SMCB's ISTE below PID's and SMC's", "count", "smcb_least_error"),
    Claim("smc_chatters_more",
          "From the figures, it is clear that conventional SMC creates more chattering in "
          "control torque compared PIDSMCB method.", "§3.5 (Fig 3.13)",
          "TV of the torque, SMC against PIDSMCB at their defaults on the 3-DOF arm "
          "(figures.chapter3)", "TV(SMC) > TV(PIDSMCB)", "count", "smc_chatters_more"),
    Claim("anfis_over_nn",
          "It is found that the neuro-fuzzy based APIDSMCB gives better performance compared "
          "to neuro APIDSMCB.", "§3.6",
          "J of the ANFIS- against the NN-scheduled law at the test levels (study.scheduling)",
          "J(ANFIS) < J(NN); " + _DIRECTION + "; also Friedman over PSO, NN, ANFIS blocked by "
          "level", _PAIRED + "; Friedman", "anfis_over_nn", "anfis_over_nn"),
    Claim("observer_superior",
          "In general, the results illustrate that the proposed observer-based controller "
          "offers a superior tracking performance and smoother control input compared to other "
          "existing methods.", "§4.13, §6.1",
          "MSE and TV per link of each NNAO law against its full-state NN law (compare.*)",
          "MSE(NNAO) < MSE(NN) and TV(NNAO) < TV(NN) on every link of every comparison", "count", "observer_superior", "observer_superior"),
    Claim("below_crlsmc",
          "From Table 4.8.3 and 4.8.4, it clear that the values of TV and 2-Norm of input for "
          "proposed methods are very small as compared to existing method CRLSMC in (Tran et "
          "al., 2015).", "§4.8 (and §4.12, 5.5, 5.9, 5.13)",
          "TV and 2-norm of the NN laws against CRLSMC's printed values",
          "below CRLSMC's on every link", "count", "not_testable_crlsmc", "below_crlsmc"),
    Claim("less_variation",
          "The box plots of control torques show that the observer-based control scheme has "
          "less variation in control input compared to other methods.", "§4.13",
          "the interquartile range of the torque per link, NNAO against NN (compare.*)",
          "IQR(NNAO) < IQR(NN) on every link", "count",
          "less_variation"),
    Claim("tracking_converges",
          "The derivation of the control law guarantees the convergence of the tracking "
          "error.", "§4.13, §6.1",
          "the tail RMS error (last 20 %) of every Ch 4-5 law at its defaults (compare.*)",
          "tail RMS < 1e-3 rad on every link", "count",
          "tracking_converges"),
    Claim("observer_converges",
          "From (4.92) and (4.93), it is clear that $\\tilde{p} \\rightarrow 0$, $\\hat{s} "
          "\\rightarrow 0$ as $t \\rightarrow \\infty$.", "§4.7, Theorem (4.92)-(4.93)",
          "q~ and p~ of the six observer-based laws (observer.convergence)",
          "|q~| <= 1e-3 rad and |p~| <= 1e-2 rad/s from some time on, every joint; partly "
          "holds in at least half", "count", "observer_converges"),
    Claim("weights_offline_pso",
          "To overcome local minima problem, the weights of both NN observer and NN "
          "approximator are adjusted off-line using PSO.", "Abstract",
          "J (ISTE) over a test horizon of three laws (NNAOSMC, NNAOBSMC, NNAOTSMC) whose "
          "initial weights W(0), W_o(0) PSO pre-trained on a shorter horizon, against the same "
          "laws from W(0) = W_o(0) = 0, both adapting on-line (weights.offline)",
          "pre-trained J <= from-zero J; " + _DIRECTION, _PAIRED, "weights_offline_pso"),
    Claim("finite_time_tsmc",
          "The finite times for proposed method (i.e., NNAOTSMC) are calculated as 0.0621 sec, "
          "0.0642 sec and 0.0639 sec for link 1, link 2, and link 3 respectively.", "§5.5",
          _SLIDING + "TSMC", _WITHIN, "count", "finite_time_tsmc"),
    Claim("finite_time_btsmc",
          "The finite times (t_s) for proposed method (i.e., NNAOBTSMC) are calculated as "
          "0.0422 sec, 0.0405 sec and 0.0438 sec for link 1, link 2 and link 3 respectively.",
          "§5.9", _SLIDING + "BTSMC", _WITHIN, "count", "finite_time_btsmc"),
    Claim("finite_time_ibtsmc",
          "The finite times (t_s) for proposed method (i.e. NNAOIBTSMC) are calculated as "
          "0.0327 sec, 0.031 sec and 0.0343 sec for link 1, link 2 and link 3 respectively.",
          "§5.13", _SLIDING + "IBTSMC", _WITHIN, "count", "finite_time_ibtsmc"),
    Claim("lab_experiment",
          "Experimental MSE values of link 1 and link 2 are $MSE_1 = 1.2 \\times 10^{-4}$ and "
          "$MSE_2 = 1.4 \\times 10^{-3}$.", "§4.8.2",
          "the lab arm's MSE under the digital effects (lab_arm)", "-", "-",
          "not_testable_lab"),
)

EXTRAS = (
    Claim("printed_magnitudes", "-", "Tables 4.5.1-5.13.3",
          "the printed MSE, TV and 2-norm against the lower bounds of the stated set-up "
          "(bounds.printed)", "every printed value at or above the least bound", "count",
          "printed_magnitudes", kind="jaxctrl extra"),
    Claim("nn_reduces_chattering_tuned", "-", "§4.8, 5.5",
          "both laws tuned by the same PSO on ISTE + w TV (chattering)",
          "the NN law's J and TV <= the base law's at every weight", "count",
          "nn_reduces_chattering_tuned", kind="jaxctrl extra"),
)
