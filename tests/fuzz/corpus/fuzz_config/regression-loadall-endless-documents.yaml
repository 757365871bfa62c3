!)t,rne
