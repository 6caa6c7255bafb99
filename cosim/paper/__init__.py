"""The paper's experiments on the co-simulated FMUs: each experiment runs scenarios of
``system.scenarios`` with the engine, checks the paper's statements and draws its figure
(``experiments``, ``bode``, ``plots``); ``report`` puts them together."""
