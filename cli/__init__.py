"""The thin click layer over pafart_tools: parse, call the library, print."""
