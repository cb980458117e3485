# Documentation site built from the Markdown in docs/ (the same files the
# repository shows).  Build: python -m mkdocs build --strict
# (tests/test_docs.py runs it, so a broken link fails the test suite).
site_name: ehdflow
site_description: Finite-volume EHD pump solver and reduced-order ring-robot model
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
strict: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn
# Reachable by link, deliberately not in the navigation: the table fragment
# docs/scripts/potential_verification.py writes (pasted into verification.md)
# and the sample breakdown report that breakdown.md links to.
not_in_nav: |
  /potential_verification_table.md
  /sample_breakdown/report.md
markdown_extensions:
  - tables
  - toc:
      permalink: true
nav:
  - Home: index.md
  - Getting started and running: running.md
  - Reproducing the paper: reproduce.md
  - "Tutorial: a new electrode geometry": tutorial.md
  - Theory: theory.md
  - "Reference: paper, corrections, verification": reference.md
  - Case-file reference: case_reference.md
  - Python API: api.md
  - Figures: figures.md
  - Verification: verification.md
  - "Benchmark: electroconvection threshold": electroconvection.md
  - Space charge: space_charge.md
  - Charge transport schemes: charge_transport.md
  - Flow: flow.md
  - "Coupled solve: Newton, stability, time averages": coupled.md
  - "Changelog of the coupled solve": changelog.md
  - "Grid convergence of the coupled pump": grid_convergence.md
  - Pump curves: pump_curves.md
  - "Pump characteristic, load, operating point": pump_characteristic.md
  - Breakdown margins: breakdown.md
  - Ring model: ring_model.md
  - Sweeps: sweeps.md
  - Guarantees: guarantees.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
