"""The *Tour* tab: six short steps a teacher can project, each setting the app up for what it explains
(Back / Next, "step k of 5"), and the glossary, shown in the tour and as hover hints on the controls.

The steps only set the page's controls (as a user would); the numbers stay with :mod:`explorer`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["GLOSSARY", "STEPS", "TourStep", "Tour", "hint", "glossary_markdown"]

GLOSSARY = {
    "SCOT": "specific cost of transport: the hip torque's absolute work over a step, per unit weight and "
            "step length (dimensionless); lower is cheaper",
    "J_coup": "the coupling integral of one step, the integral of s w B3 dt: how much the controlled motion "
              "changes the uncontrolled velocity over the step (√kg·m/s)",
    "s": "the uncontrolled velocity: the part of dq along Yp, the direction the hip torque cannot push "
         "(√kg·m/s)",
    "w": "the controlled velocity: the part of dq along Y, the direction the hip torque acts in (√kg·m/s)",
    "B3": "the coupling coefficient B3(q) = <∇_Yp Y, Yp>_M: how much the controlled direction Y turns "
          "towards Yp as the configuration moves along Yp; in ds/dt = -s w B3 - B5 it multiplies s w "
          "(1/(√kg·m))",
    "RoA": "region of attraction: the disturbances of the stance leg's angle and velocity (q2, dq2), at one "
           "phase of the step, from which the walk returns to its limit cycle (on level ground) and never falls",
    "phase": "how far through the step the walk is: 0 % at the step's start, 100 % at heel strike "
             "(measured by the stance leg's angle q2)",
}


def hint(*terms: str) -> str:
    """The glossary's entries for ``terms``, one line each, for a control's hover hint."""
    return "\n".join(f"{t}: {GLOSSARY[t]}" for t in terms)


def glossary_markdown() -> str:
    return "\n".join(f"- **{term}**: {text}" for term, text in GLOSSARY.items())


@dataclass(frozen=True)
class TourStep:
    """One step: its title, its text (markdown) and what it sets up (see :meth:`Tour.go`)."""

    title: str
    text: str
    arrows: bool = False  # the Y, Yp arrows at the hip
    compare: str = ""  # "extremes": the coupling-maximising gait compared with the minimising one
    sigma_cm: float = 0.0  # terrain noise
    seed: int = 0  # the terrain's seed (with sigma_cm > 0)
    speed: float = 1.0  # animation speed
    model: str = "two-link"  # the biped walked (the Model choice)


STEPS = (
    TourStep("The model and its coordinates",
             "A planar biped of two rigid legs joined at the hip, with a point mass there and point feet. "
             "Its configuration is two angles: **q2**, the stance leg's angle from the vertical (positive "
             "with the hip ahead of the foot), and **q1**, the angle between the legs. Only the hip has a "
             "motor (torque u on q1): q2 is *uncontrolled*, the biped falls forward along it. Watch the "
             "stance leg (dark blue) rotate over its foot while the hip swings the other leg forward."),
    TourStep("Splitting the velocity into w and s",
             "The mass matrix M gives the velocities a length (kinetic energy). In it the velocity splits "
             "as **dq = w Y + s Yp**: **Y** (green arrow) is the direction the hip torque pushes, **Yp** "
             "(purple) the direction M-orthogonal to it, which no torque reaches. The arrows stand at the "
             "hip in the (q1, q2) plane: q1 along the walk, q2 up, each drawn 35 cm long. **w** is the "
             "controlled velocity, **s** the uncontrolled one. The animation runs at half speed: the "
             "arrows turn with the configuration.",
             arrows=True, speed=0.5),
    TourStep("The coupling s w B3 along a step",
             "s obeys **ds/dt = -s w B3 - B5**: gravity (B5) and the *coupling* s w B3, through which the "
             "controlled motion w changes the uncontrolled velocity s. In the Plots tab on the right, the "
             "first plot is s w B3 with a cursor at the animation's instant (scrub *Time* in the Walk tab "
             "to move it); the integral of it over a step is **J_coup**.", speed=0.5),
    TourStep("Maximising and minimising the coupling",
             "Two built-in gaits walk at the same speed, one optimised to make the coupling integral as "
             "large as it can be, the other as small: the first is the Gait, the second is compared with "
             "it (in orange, in the second lane and in every plot as series B). The status line compares "
             "their SCOT and J_coup.", compare="extremes"),
    TourStep("Robustness: rough ground and the region of attraction",
             "The ground now has random steps (terrain sigma 0.5 cm, Model tab; change the seed for "
             "another ground). Does the walk survive? The walk on show answers for this ground. The **RoA** "
             "asks another question, on level ground (the only ground with a limit cycle to return to): in "
             "the *Optimise / RoA* tab, *Estimate RoA* finds which disturbances of the stance leg's angle and "
             "velocity (q2, dq2), at a phase of the step, the walk recovers from, and draws the band of them.",
             sigma_cm=0.5),
    TourStep("More links: a biped with a torso",
             "The same questions for a **three-link** biped (two legs and a torso, two motors: hip and torso; "
             "choose **five-link** in *Model* for knees too). One direction is still uncontrolled, so there is "
             "one s; the coupling now has **one term per motor**, s w_p B3^p (one curve each in the first "
             "plot, their sum in black). Its max-coupling gait (blue) walks beside its min-coupling gait "
             "(orange); the phase portrait plots the phase variable θ and its rate, with each limit cycle and "
             "its Floquet multipliers. In the *Model* tab the plant's masses and lengths can be changed while "
             "the controller keeps its model: watch the status line say when, and why, the biped falls. The "
             "*Optimise / RoA* tab works on the model chosen.", compare="extremes", model="three-link"),
    TourStep("The three-link on rough ground",
             "The three-link's SCOT gait on random ground four times as rough as step 5's (terrain sigma 2 cm, "
             "seed 0, Model tab): before each step the next foothold is raised or lowered by a draw from N(0, "
             "sigma), drawn as one step of ground per foothold (every other one darker). The status line says "
             "whether the biped walks every step or in which step it falls, why, and how high that step's landing "
             "point was. Change the *Terrain seed* for another ground, or lower sigma: at 1 cm it walks on. The "
             "three-link takes ground about five times rougher than the two-link, the five-link hardly any. The "
             "*Link to this view* carries the ground.",
             sigma_cm=2.0, model="three-link"),
)


class Tour:
    """The tour's controls in the current GUI container; ``apply(step)`` sets the app up for a step."""

    def __init__(self, gui: Any, apply: Callable[[TourStep], None]) -> None:
        self._apply = apply
        self.index = 0
        self.counter = gui.add_markdown("")
        self.text = gui.add_markdown("")
        self.preparing = gui.add_markdown("")  # see note()
        self.back = gui.add_button("Back", disabled=True)
        self.next = gui.add_button("Next")
        self.start = gui.add_button("Start the tour", hint="sets the page up for step 1")
        with gui.add_folder("Glossary", expand_by_default=False):
            self.glossary = gui.add_markdown(glossary_markdown())
        self.back.on_click(lambda _ev: self.go(self.index - 1))
        self.next.on_click(lambda _ev: self.go(self.index + 1))
        self.start.on_click(lambda _ev: self.go(0))
        self._show()

    def _show(self) -> None:
        step = STEPS[self.index]
        self.counter.content = f"**Step {self.index + 1} of {len(STEPS)}: {step.title}**"
        self.text.content = step.text
        self.back.disabled = self.index == 0
        self.next.disabled = self.index == len(STEPS) - 1

    def note(self, preparing: str | None) -> None:
        """Under the step's text, what the page is still preparing (``None``: nothing), since until it is ready
        the page is not as the steps describe (the gait's own step on level ground, no phase portrait)."""
        text = (f"*Not yet as described here:* {preparing}. The step's walk follows by itself when it is ready."
                if preparing else "")
        if self.preparing.content != text:
            self.preparing.content = text

    def go(self, index: int) -> None:
        """Show step ``index`` (clamped to the tour) and set the app up for it."""
        self.index = min(max(index, 0), len(STEPS) - 1)
        self._show()
        self._apply(STEPS[self.index])
