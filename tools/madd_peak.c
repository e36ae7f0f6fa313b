/* The arithmetic peak of one core for the golden model's exact int8 arithmetic
 * (docs/design.md section 12): the clock from a chain of dependent 1-cycle adds, then the rate
 * of AVX2 vpmaddwd (16 i16 x i16 products summed in pairs into 8 i32) each followed by the
 * vpaddd that accumulates it, on six independent accumulators, no loads. Times are the
 * thread's CPU time, so other processes on the machine do not count.
 *
 *   gcc -O2 -mavx2 tools/madd_peak.c -o /tmp/madd_peak && /tmp/madd_peak
 */
#include <immintrin.h>
#include <stdio.h>
#include <time.h>
static double now(void){struct timespec t;clock_gettime(CLOCK_THREAD_CPUTIME_ID,&t);return t.tv_sec+t.tv_nsec*1e-9;}
int main(void){
  const long N=200000000;
  /* The clock: four dependent 1-cycle adds per iteration. */
  long x=0; double t0=now();
  for(long i=0;i<N;i++){ __asm__ volatile("add $1,%0\n\tadd $1,%0\n\tadd $1,%0\n\tadd $1,%0":"+r"(x)); }
  double tc=now()-t0; double hz=4.0*N/tc;
  /* Twelve vpmaddwd + vpaddd pairs per iteration into six accumulators. */
  const long M=50000000; t0=now();
  for(long i=0;i<M;i++){
    __asm__ volatile("vpmaddwd %%ymm14,%%ymm15,%%ymm0\n\tvpaddd %%ymm0,%%ymm8,%%ymm8\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm1\n\tvpaddd %%ymm1,%%ymm9,%%ymm9\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm2\n\tvpaddd %%ymm2,%%ymm10,%%ymm10\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm3\n\tvpaddd %%ymm3,%%ymm11,%%ymm11\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm4\n\tvpaddd %%ymm4,%%ymm12,%%ymm12\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm5\n\tvpaddd %%ymm5,%%ymm13,%%ymm13\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm0\n\tvpaddd %%ymm0,%%ymm8,%%ymm8\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm1\n\tvpaddd %%ymm1,%%ymm9,%%ymm9\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm2\n\tvpaddd %%ymm2,%%ymm10,%%ymm10\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm3\n\tvpaddd %%ymm3,%%ymm11,%%ymm11\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm4\n\tvpaddd %%ymm4,%%ymm12,%%ymm12\n\t""vpmaddwd %%ymm14,%%ymm15,%%ymm5\n\tvpaddd %%ymm5,%%ymm13,%%ymm13\n\t" ::: "xmm0","xmm1","xmm2","xmm3","xmm4","xmm5","xmm8","xmm9","xmm10","xmm11","xmm12","xmm13");
  }
  double tm=now()-t0;
  double madd_per_s=12.0*M/tm;
  printf("clock %.3f GHz (dependent adds)\n", hz/1e9);
  printf("vpmaddwd+vpaddd ymm: %.3f G/s = %.2f per cycle = %.1f G int8 MAC/s (16 MAC each) \n", madd_per_s/1e9, madd_per_s/hz, 16*madd_per_s/1e9);
  return 0;
}
