# Jupyter Book settings for the series; nerffeat_lite/course/book.py adds the table of contents.
title: "nerffeat-lite: NeRF-based 6D pose estimation, step by step"
author: nerffeat-lite
copyright: ""
only_build_toc_files: true
execute:
  execute_notebooks: "off"   # the book shows the committed, executed notebooks
parse:
  myst_enable_extensions:
    - dollarmath
    - amsmath
  myst_heading_anchors: 3
html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
launch_buttons:
  notebook_interface: ""
sphinx:
  extra_extensions:
    - sphinx-mathjax-offline   # MathJax served from the book itself: no network needed
  config:
    html_show_sourcelink: false
    html_last_updated_fmt: ""
    nb_merge_streams: true
