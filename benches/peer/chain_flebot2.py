"""FLEBOT II as a kinematic chain (docs/chain-design.md), checked symbolically: the chain
Rx(t1) Rz(t2) ([L2, ey2, ez2] + (I + [phi]x) Rz(t3) [L3, ey3, ez3]) to first order in the
deflections (phi linear in e) equals models/flebot2.toml's tip, and Rx(t1) Rz(t2) [L2, ey2, ez2]
its r3 exactly. Prints [0, 0, 0] twice. pip install sympy; python3 benches/peer/chain_flebot2.py
"""
import sympy as sp
t1,t2,t3,ey2,ey3,ez2,ez3,L2,L3,px,py,pz,eps=sp.symbols('t1 t2 t3 ey2 ey3 ez2 ez3 L2 L3 px py pz eps')
def Rx(a): return sp.Matrix([[1,0,0],[0,sp.cos(a),-sp.sin(a)],[0,sp.sin(a),sp.cos(a)]])
def Rz(a): return sp.Matrix([[sp.cos(a),-sp.sin(a),0],[sp.sin(a),sp.cos(a),0],[0,0,1]])
def skew(v): return sp.Matrix([[0,-v[2],v[1]],[v[2],0,-v[0]],[-v[1],v[0],0]])
phi=sp.Matrix([px,py,pz])  # treat phi as first order in e (they are linear in e)
p = Rx(t1)*Rz(t2)*(sp.Matrix([L2,ey2,ez2]) + (sp.eye(3)+skew(phi))*Rz(t3)*sp.Matrix([L3,ey3,ez3]))
# first order in e: scale every deflection and phi by eps, take the eps^0 + eps^1 terms
sub={ey2:eps*ey2,ey3:eps*ey3,ez2:eps*ez2,ez3:eps*ez3,px:eps*px,py:eps*py,pz:eps*pz}
plin = p.subs(sub,simultaneous=True).applyfunc(lambda x: sp.series(sp.expand(x),eps,0,2).removeO().subs(eps,1))
S1,C1,S2,C2,S3,C3=sp.sin(t1),sp.cos(t1),sp.sin(t2),sp.cos(t2),sp.sin(t3),sp.cos(t3)
S23,C23=sp.sin(t2+t3),sp.cos(t2+t3)
reach = L2*S2 + L3*S23 + L3*C23*pz + ey2*C2 + ey3*C23
lateral = -L3*C3*py + L3*S3*px + ez2 + ez3
tip = sp.Matrix([L2*C2 + L3*C23 - ey2*S2 - ey3*S23 - L3*S23*pz, C1*reach - S1*lateral, S1*reach + C1*lateral])
print([sp.simplify(sp.expand_trig(plin[i]-tip[i])) for i in range(3)])
r3 = Rx(t1)*Rz(t2)*sp.Matrix([L2,ey2,ez2])
r3s = sp.Matrix([L2*C2 - ey2*S2, C1*(L2*S2 + ey2*C2) - S1*ez2, S1*(L2*S2 + ey2*C2) + C1*ez2])
print([sp.simplify(r3[i]-r3s[i]) for i in range(3)])
