# The same pipeline on the quick preset (a few episodes, a small camera and network): `make reproduce-quick`.
# It checks the plumbing in a couple of minutes; its numbers mean nothing.
name: quick
experiment: quick
seeds: [0]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: []
acc: []
acca: []
safety_drives: 8   # the safety campaign: drives per lead and weather
# jobs: N caps the runs side by side; left out, as many as the cores allow (cores / threads)
threads: 1
