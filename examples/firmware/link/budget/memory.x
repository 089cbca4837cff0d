/* The budget of issue 28 for the paper's law with the model: 64 KiB of flash, 16 KiB of RAM
   (placed in the mps2-an500's SSRAM1 and SSRAM 2&3; a build that does not fit fails to link,
   and the stack, which grows down from the top of this RAM, is measured by paint and scan). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 64K
  RAM : ORIGIN = 0x20000000, LENGTH = 16K
}
