"""Reading and writing files: HALCON pose and camera-parameter files, result files.

Every writer is atomic (a temporary file in the target folder, then ``os.replace``) and refuses to overwrite an
existing file unless asked (``overwrite=True``). Every reader gets its bytes from
:func:`graphcal.io.limits.read_limited` (a size limit per kind of file) and parses YAML / JSON with
:mod:`graphcal.io.yaml_text`.
"""
