from forksim.cli._launch import entry

entry()
