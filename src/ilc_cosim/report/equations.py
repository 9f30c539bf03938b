"""The learning laws of a run as typeset equations (matplotlib mathtext), from the law's
``type`` and ``mode`` in run.json: the paper's equations 1-5 and their variants."""

from __future__ import annotations

__all__ = ["law_equations"]

#: the in-trial and between-trial parts, by mode; {K} is the gain symbol pair
_UPDATE = {
    "current": r"$u_{k+1}(t) = Q\,[(1-\gamma)\,u_k](t) + {Kp}\,e_{k+1}(t)"
               r" + {Kd}\,\dot e_{k+1}(t)$",
    "previous": r"$u_{k+1}(t) = Q\,[(1-\gamma)\,u_k + {Kp}\,e_k + {Kd}\,\dot e_k]"
                r"(t + \lambda\Delta t)$",
    "both": r"$u_{k+1}(t) = Q\,[(1-\gamma)\,u_k + {Kp}\,e_k + {Kd}\,\dot e_k](t + \lambda\Delta t)"
            r" + {Kp}\,e_{k+1}(t) + {Kd}\,\dot e_{k+1}(t)$",
    "parallel": r"$u_{k+1}(t) = f_{k+1}(t) + K_{p,\mathrm{fb}}\,e_{k+1}(t)"
                r" + K_{d,\mathrm{fb}}\,\dot e_{k+1}(t),\quad f_{k+1} = Q\,[(1-\gamma)\,f_k"
                r" + {Kp}\,e_k + {Kd}\,\dot e_k](t + \lambda\Delta t)$",
}
_FIXED = (r"K_p", r"K_d")
_SELF = (r"K_p(e_{k+1})", r"K_d(e_{k+1})")
_SELF_PREV = (r"K_p(e_k)", r"K_d(e_k)")
_SELF_GAINS = (
    r"$k_{p,i}(e) = a_{p,i} + b_{p,i}\,\left(1 - \mathrm{sech}(c_{p,i}\,e_i)\right)$",
    r"$k_{d,i}(e) = a_{d,i} + \dfrac{b_{d,i}}{1 + c_{d,i}\,\exp(d_{d,i}\,e_i)}$",
)
_MODEL_BASED = r"$f_{k+1} = f_k + L\,e_k,\quad L \mathrm{\ from\ the\ identified\ plant\ model}$"

_WHERE = ("k: trial; e = r - y: tracking error; u: input; Q: zero-phase low-pass Q-filter "
          "(identity without one); γ: forgetting factor; λ: lead in samples of Δt; "
          "f: the stored feed-forward of a parallel law.")


def law_equations(law: dict) -> tuple[list[str], str]:
    """Mathtext equations of the law ``law`` (a run.json law entry) and one sentence that
    names its kind.

    Returns
    -------
    equations : list of str
        Mathtext strings (``$...$``), one per displayed line.
    kind : str
        E.g. ``"fixed-gain PD-ILC, current-trial mode (paper eqs. 1, 2, 5)"``.
    """
    kind, mode = law.get("type", ""), law.get("mode", "current")
    if kind not in ("pd", "self_learning"):
        return [_MODEL_BASED], f"model-based update ({kind}), {mode} mode"
    self_learning = kind == "self_learning"
    gains = (_SELF if mode == "current" else _SELF_PREV) if self_learning else _FIXED
    template = _UPDATE.get(mode, _UPDATE["current"])
    update = template.replace("{Kp}", gains[0]).replace("{Kd}", gains[1])
    eqs = [update] + (list(_SELF_GAINS) if self_learning else [])
    paper = {"current": " (the paper's eqs. 1, 2, 5" + (" with 3, 4)" if self_learning else ")"),
             "previous": " (Arimoto-type, between trials)", "both": " (open-closed loop)",
             "parallel": " (fixed PD feedback, learned feed-forward)"}.get(mode, "")
    name = "self-learning PD-ILC" if self_learning else "fixed-gain PD-ILC"
    if mode == "parallel":
        name = "parallel ILC"
    return eqs, f"{name}, {mode} mode{paper}"


def where_text() -> str:
    """The symbols of the equations, in one sentence."""
    return _WHERE
