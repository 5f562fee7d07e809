"""Turn the raw results of benchmarks/run.sh into docs/benchmarks.md and docs/benchmarks.png (`python -m report`)."""
# Layout: load (the raw files) -> results (one RESULTS dir loaded, the numbers the sections share; stats: medians
# and the flop model) -> one module per group of sections (overview, targets, cpp_tables, python_tables, profiles;
# each `section_*` returns the lines of one section, cells formats them) -> build (joins them in SECTIONS order and
# writes the files; figure draws the plot) <- __main__ (the command line).
# Only what the RESULTS dir determines is generated here: prose about one run's findings, this machine, and the
# history measured by hand is in docs/benchmarks-notes.md (hand-written), which the report links to.
