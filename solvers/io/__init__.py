"""Files: images through OpenImageIO (``image_io``) and sparse-render files (``sparse_file``)."""
