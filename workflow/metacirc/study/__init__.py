"""The study: its schema (:mod:`~metacirc.study.schema`), its entries' settled settings
(:mod:`~metacirc.study.entries`), which swept method serves which application
(:mod:`~metacirc.study.roles`), the parse-time checks with one entry point
(:mod:`~metacirc.study.checks`) and the stages' seeds (:mod:`~metacirc.study.seeds`).

Read by the rules (``workflow/rules/common.smk``) when the workflow is parsed, and by the
stages' scripts for an entry's settings; ``python -m metacirc.study FILE...`` checks config
files.
"""
