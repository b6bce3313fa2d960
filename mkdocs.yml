site_name: lvca-cosim
site_description: Co-simulation of multi-operator, multi-robot teleoperation with collision avoidance on the linear velocity only (LVCA), through FMI.
docs_dir: docs
strict: true
use_directory_urls: false
# a bundled example's npm packages and the build's own hooks are no pages (tests/test_docs_site.py skips them too);
# the roslibjs example is a project to build with npm (docs/roslibjs.md), not a page of the site
exclude_docs: |
  node_modules/
  hooks/
  examples/

# the docstrings' Sphinx roles rendered as code
hooks:
  - docs/hooks/sphinx_roles.py

# every relative link and anchor checked: a broken one is a warning, and --strict an error
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - attr_list

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]

# the order of docs/index.md (tests/test_docs_site.py checks it)
nav:
  - Start:
      - "Home": index.md
      - "Installing": install.md
      - "Your own system: a walk-through": walkthrough.md
  - Using it:
      - "Scenario files": scenario-files.md
      - "Scenario files: every key": scenario.md
      - "The command line": cli.md
      - "The Python API": api.md
      - "Figures, animation and stalls": figures.md
      - "Regression tests": regress.md
      - "Monte-Carlo sweeps": sweep.md
      - "Taking a run elsewhere": export.md
      - "People in the loop": people.md
      - "Live runs": live.md
      - "The operator station": live-station.md
      - "The live station protocol": live-protocol.md
      - "A browser page with roslibjs": roslibjs.md
      - "Force-feedback devices": devices.md
      - "User studies": study.md
  - The method and the models:
      - "The LVCA method": method.md
      - "The LVCA filter": filter.md
      - "Baselines": baselines.md
      - "Network delays": delays.md
      - "The haptic loop": haptics.md
      - "The robot plants": plant.md
      - "The FMUs": fmus.md
      - "The operators": operators.md
      - "Control analysis of any plant": analysis.md
      - "Control analysis: the plants measured": control.md
  - Results:
      - "Results": results.md
      - "Benchmarks": benchmarks.md
  - Inside:
      - "Architecture": architecture.md
      - "API reference: orchestrator": reference/orchestrator.md
      - "API reference: orchestrator.testing": reference/testing.md
      - "API reference: lvca": reference/lvca.md
