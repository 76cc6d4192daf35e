# All five paper scenarios. A node with `names` means "each listed scenario in turn"
# (parce_bench.sim.scenarios.scenarios_from_config); every name is a file in this folder.
names: [astro1, astro2, habitat1, ladder1, ladder2]
