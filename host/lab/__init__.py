"""The lab's files and the record: aaa.c, addresss.c, aaact.c, aaaref.c, sidecar and record;
the RPL procedures that read and write them."""
