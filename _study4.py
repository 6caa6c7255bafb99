import numpy as np
from scipy.optimize import linear_sum_assignment
from maglev import timing
from maglev.config import ControllerConfig
from maglev.design import design_dof, dof_model, sampled_loop_poles, flatten_dof, interpolate_dofs
import numpy as np
c = ControllerConfig(); Ts = c.Ts; hmin, hmax = c.served_steps
worst = {}
for kind in (0, 1):
  for delay in (0, 1):
    for dof in (0, 1):
      for g_op in (4e-3, 5.49e-3, 8e-3):
        model = dof_model(c.params, dof, g_op, 0.0)
        mk = lambda T: design_dof(model, T, c.tau, kind, delay, True, True, c.observer_speeds)
        for h in list(np.geomspace(hmin, hmax, 31)) + [hmin, hmax]:
            h = timing.design_period(h, Ts, hmin, hmax)
            nd = timing.design_nodes(h, Ts, hmin, hmax)
            if nd is None: continue
            E = mk(h); D = interpolate_dofs([np.array(flatten_dof(mk(t))) for t in nd[0]], nd[1], [E])[0]
            le = sampled_loop_poles(E, model, h, kind, delay); li = sampled_loop_poles(D, model, h, kind, delay)
            cost = np.abs(le[:, None] - li[None, :]); r, cc = linear_sum_assignment(cost)
            d = cost[r, cc].max()
            worst[kind, delay] = max(worst.get((kind, delay), (0, 0, 0)), (round(d, 4), round(np.abs(li).max(), 4), h))
print(worst)
