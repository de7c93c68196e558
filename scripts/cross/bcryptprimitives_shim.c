/* ProcessPrng for wine 8.0 (Debian bookworm), which has no bcryptprimitives.dll.
 *
 * Rust's std (1.78 and later) imports ProcessPrng from bcryptprimitives.dll to
 * seed its hash maps; every Windows since 10 has it, wine gained it in 9.x.
 * cross_check.py builds this file into a bcryptprimitives.dll beside the
 * driver (the loader searches the executable's folder first) so the units'
 * DLLs load under the older wine. It is never part of an FMU. */
#include <windows.h>

/* advapi32's RtlGenRandom, exported by name SystemFunction036. */
BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length) {
    while (length > 0) {
        ULONG chunk = length > 0x10000000 ? 0x10000000 : (ULONG)length;
        if (!SystemFunction036(data, chunk)) return FALSE;
        data += chunk;
        length -= chunk;
    }
    return TRUE;
}
