"""The bottom of the suite, used by every package: the parameter schema and its checks (`parameters`,
`parameter_spec`), where the shipped files are (`config_files`), how kernels are compiled (`compiled`),
the command lines' argument checks (`cli_types`)."""
