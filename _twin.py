import random
from maglev.controller import MaglevController
from maglev.plant import MaglevPlant, PlantInputs
from native import controller_ctypes as cc
lib = cc.Library(cc.build()[0])
rng = random.Random(16)
plant, py, c = MaglevPlant(), MaglevController(), cc.CController(lib)
worst = 0.0
for k in range(3000):
    h = rng.uniform(0.5e-3, 2e-3)
    e = py.step(h, plant.gaps, plant.currents, 5.49e-3, 1)
    ec = c.step(h, plant.gaps, plant.currents, 5.49e-3, 1)
    worst = max(worst, max(abs(a - b) for a, b in zip(e, ec)))
    plant.step(h, PlantInputs(e))
print("max |e_py - e_c| over 3000 mixed steps:", worst, "gap", plant.gaps[0])
