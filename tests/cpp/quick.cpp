#include <vorotrack/vorotrack.hpp>
#include <cstdio>
int main(){
  double R[12*3]; int c=0;
  for(int a=0;a<3;++a) for(int sa=-1;sa<=1;sa+=2) for(int sb=-1;sb<=1;sb+=2){ double r[3]={0,0,0}; r[a]=sa*0.5; r[(a+1)%3]=sb*0.5; for(int l=0;l<3;++l) R[3*c+l]=r[l]; ++c;}
  double A[12], G[36];
  vorotrack::CellOutputs o; o.face_areas=A; o.gradient=G;
  auto s = vorotrack::lasserre_cell(R,nullptr,12,o);
  printf("V=%.16g status=%s nf=%d A0=%.16g G0=%g %g %g\n", s.volume, vorotrack::status_name(s.status), s.n_faces, A[0], G[0],G[1],G[2]);
  double C[18]={0.5,0,0,-0.5,0,0,0,0.5,0,0,-0.5,0,0,0,0.5,0,0,-0.5};
  s = vorotrack::lasserre_cell(C,nullptr,6,o); printf("cube V=%.16g %s G0=%g %g %g\n", s.volume, vorotrack::status_name(s.status),G[0],G[1],G[2]);
}
