"""Shared helpers for the rig tests: a short simulated trial file."""

import textwrap

import pytest


def trial_toml(out="trial.csv", reference_trial=None, speedup=6.0, steps=None, extra="",
               simulate_extra="", safety="", pump=""):
    steps = steps or """
        [[step]]
        action = "deflate"
        volume = "16mL"
        rate = "70mL/min"
        arm = [{pose = "press", at = "0s"}]

        [[step]]
        action = "idle"
        duration = "2s"
        arm = [{pose = "lift", at = "0.2s"}]

        [[step]]
        action = "inflate"
        volume = "16mL"
        rate = "70mL/min"
    """
    ref = f'reference_trial = "{reference_trial}"' if reference_trial else ""
    return textwrap.dedent(f"""
        [trial]
        name = "test"
        out = "{out}"
        {ref}
        live_plot_s = "1s"

        [pump]
        diameter = "26.7mm"
        syringe_volume = "150mL"
        poll = "0.1s"
        {pump}

        [sensor]
        rate = "200Hz"
        autozero = "1s"

        [system]
        syringe_start = "100mL"
        tubes = "5mL"

        [arm]
        kind = "simulated"
        speed = "3mm/s"
        acceleration = 0.5
        start = "above"
        [arm.poses]
        above = [0.0, -0.3, 0.006, 0.0, 3.14159, 0.0]
        press = [0.0, -0.3, -0.005, 0.0, 3.14159, 0.0]
        lift  = [0.0, -0.3, 0.030, 0.0, 3.14159, 0.0]
        {textwrap.dedent(steps)}
        [safety]
        max_deflated = "30mL"
        timeout = "120s"
        {safety}

        [simulate]
        speedup = {speedup}
        object_radius = "15mm"
        noise = "2Pa"
        offset = "15Pa"
        seed = 1
        {simulate_extra}
        {extra}
    """)


@pytest.fixture
def make_trial(tmp_path):
    def make(name="trial.toml", **kw):
        p = tmp_path / name
        p.write_text(trial_toml(**kw))
        return p
    return make
