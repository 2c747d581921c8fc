"""``daac sweep``: many training runs (seeds x constants) on Ray Tune, with one report.

``spec`` reads and checks the sweep file, ``trial`` runs one trial (train, resume,
evaluate) in plain Python, ``report`` writes sweep.json / sweep.md and ``ray_runner``
spreads the trials over a local or remote Ray cluster. Layer: an app (imports agents
and eval, never imported by them).
"""
