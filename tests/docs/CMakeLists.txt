# The man pages (docs/*.1, docs/*.8) against the programs' --help.
fccmesh_test(man_pages SOURCES test_man_pages.c TIMEOUT 60)
